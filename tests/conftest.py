"""Shared pytest fixtures.

``fmus``: name -> absolute Path of every FMU whose sources exist, built (only when missing or
stale) into the default folder models/build/fmus/. An FMU whose source folder is absent is
simply not a key (its tests then fail with KeyError); one that failed to compile raises, on
lookup, a BuildError holding the compiler log, so its tests fail loudly with the reason.
"""

from __future__ import annotations

import zipfile

import pytest


class _FmuSet(dict):
    def __init__(self, built, failures):
        super().__init__(built)
        self.failures = dict(failures)

    def __missing__(self, name):
        if name in self.failures:
            from models.build import BuildError

            raise BuildError(f"FMU {name} failed to build:\n{self.failures[name][-4000:]}")
        raise KeyError(name)


@pytest.fixture(scope="session")
def fmus():
    from models.build import build_fmus

    built = build_fmus(strict=False)
    return _FmuSet(built, build_fmus.failures)


@pytest.fixture(scope="session")
def fmus3():
    """As ``fmus``, the FMI 3.0 Co-Simulation builds of the same model.c (models/build/fmus/fmi3/)."""
    from models.build import build_fmus

    built = build_fmus(strict=False, fmi_version=3)
    return _FmuSet(built, build_fmus.failures)


@pytest.fixture(scope="session")
def fmu_sets(fmus, fmus3):
    """FMI version (2 or 3) -> its FMU set, for tests parametrised over both versions."""
    return {2: fmus, 3: fmus3}


class LoggedSlave:
    """An instantiated fmpy FMU2Slave whose log messages are collected in ``messages``
    (list of (status, text)); ``vr[name]`` is the value reference of a variable."""

    def __init__(self, path, unzip_dir, instance_name="test", logging_on=False):
        from fmpy import read_model_description
        from fmpy.fmi1 import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []

        def _log(env, name, status, category, message):
            self.messages.append((status, message.decode("utf-8", "replace")))

        # The callbacks (and the ctypes thunk) must outlive the instance: keep references.
        self._logger = fmi2CallbackLoggerTYPE(_log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(unzip_dir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        self.freed = False

    def errors(self) -> str:
        return "\n".join(text for status, text in self.messages if status >= 3)

    def free(self):
        if not self.freed:
            self.fmu.freeInstance()
            self.freed = True


class _Fmi3Calls:
    """An fmpy FMU3Slave behind the FMI 2.0 method names the FMU tests call (getReal is
    fmi3GetFloat64, ...), so one test exercises both builds. FMI 3.0 has no setupExperiment:
    its start time is kept and handed to enterInitializationMode, where FMI 3.0 takes it."""

    def __init__(self, slave) -> None:
        self.slave = slave
        self.component = slave.component
        self._start = 0.0

    def __getattr__(self, name):  # raw fmi3* entry points and anything not renamed
        return getattr(self.slave, name)

    def setupExperiment(self, tolerance=None, startTime=0.0, stopTime=None):
        self._start = startTime

    def enterInitializationMode(self):
        return self.slave.enterInitializationMode(startTime=self._start)

    def doStep(self, t, h, noSetFMUStatePriorToCurrentPoint=True):
        return self.slave.doStep(t, h, noSetFMUStatePriorToCurrentPoint)

    def getReal(self, vr):
        return self.slave.getFloat64(vr)

    def setReal(self, vr, values):
        return self.slave.setFloat64(vr, values)

    def getInteger(self, vr):
        return self.slave.getInt32(vr)

    def setInteger(self, vr, values):
        return self.slave.setInt32(vr, values)

    def getFMUstate(self):
        return self.slave.getFMUState()

    def setFMUstate(self, state):
        return self.slave.setFMUState(state)

    def freeFMUstate(self, state):
        return self.slave.freeFMUState(state)

    def serializeFMUstate(self, state):
        return self.slave.serializeFMUState(state)

    def deSerializeFMUstate(self, data, state=None):
        return self.slave.deserializeFMUState(data, state)


FMI3_TYPE_NAMES = {"Float64": "Real", "Int32": "Integer"}


class LoggedSlave3(LoggedSlave):
    """As :class:`LoggedSlave`, an FMI 3.0 FMU3Slave; ``fmu`` speaks the FMI 2.0 method names
    (:class:`_Fmi3Calls`) and ``md``'s variables carry the FMI 2.0 type names (Float64 -> Real,
    Int32 -> Integer), so that the tests read both versions alike."""

    version = 3

    def __init__(self, path, unzip_dir, instance_name="test", logging_on=False):
        from fmpy import read_model_description
        from fmpy.fmi3 import FMU3Slave

        self.md = read_model_description(str(path))
        for v in self.md.modelVariables:
            v.type = FMI3_TYPE_NAMES.get(v.type, v.type)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []

        def _log(env, status, category, message):
            self.messages.append((status, message.decode("utf-8", "replace")))

        slave = FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=str(unzip_dir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        slave.instantiate(loggingOn=logging_on, logMessage=_log)
        self.fmu = _Fmi3Calls(slave)
        self.freed = False


LoggedSlave.version = 2


@pytest.fixture
def open_slave(tmp_path_factory):
    """open_slave(fmu_path) -> LoggedSlave, or LoggedSlave3 for an FMI 3.0 FMU (instantiated;
    freed after the test)."""
    from fmpy import extract

    opened = []
    unzipped = {}

    def _open(path, **kwargs):
        if path not in unzipped:
            unzipped[path] = extract(str(path), unzipdir=str(tmp_path_factory.mktemp("fmu")))
        with zipfile.ZipFile(path) as z:
            fmi3 = b'fmiVersion="3.0"' in z.read("modelDescription.xml")
        s = (LoggedSlave3 if fmi3 else LoggedSlave)(path, unzipped[path], **kwargs)
        opened.append(s)
        return s

    yield _open
    for s in opened:
        s.free()
