"""Build the FMUs from their C sources: generate the variables, codegen (Panda), CMake, then zip
each ``.fmu``, as FMI 2.0 (``<out>/<FMU>.fmu``) or FMI 3.0 Co-Simulation (``<out>/fmi3/<FMU>.fmu``)
from the same model.c (``fmi_version``; ``robust build`` makes both).

Each archive is also a source FMU: ``sources/`` holds every C file it was compiled from
(generated code included) and the description lists them (FMI 2.0 ``<SourceFiles>``, FMI 3.0
``sources/buildDescription.xml``), so ``fmpy compile`` rebuilds the binary on another machine.

Each FMU's ``modelDescription.xml``, ``model_variables.h`` and ``model_variables.c`` are generated
by :mod:`models.generate` from the one declaration of its variables (:mod:`models.variables`) into
``models/build/variables/<FMU>/``. An FMU is rebuilt only when its archive is missing or older
than any of its sources: the shared glue (``models/fmu_src/common``), its own folder (C files,
headers), the CMake file, the declarations (``models/variables.py``, ``robust_core/params.py``)
and, for the FMUs compiling the CasADi-generated Panda code, ``models/codegen_panda.py`` and
``robust_core/robot/panda.py``.

Several processes (engineers' test runs) may build at once: an exclusive lock on
``models/build/.lock`` serialises them, and every ``.fmu`` is written through a temporary file
and a rename, so a reader never loads half an archive. A built ``.fmu`` carries the mtime of
the newest source as it was when its build started, so a source edited while the compiler runs
still leaves it stale.
"""

from __future__ import annotations

import fcntl
import importlib.util
import io
import os
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from robust_core.errors import UserError
from robust_core.io.atomic import atomic_write_bytes

__all__ = [
    "BuildError",
    "SRC_DIR",
    "BUILD_DIR",
    "DEFAULT_OUT_DIR",
    "FMI_VERSIONS",
    "available_fmus",
    "build_fmus",
    "fmu_dir",
]

MODELS_DIR = Path(__file__).resolve().parent
REPO_DIR = MODELS_DIR.parent
SRC_DIR = MODELS_DIR / "fmu_src"
BUILD_DIR = MODELS_DIR / "build"
DEFAULT_OUT_DIR = BUILD_DIR / "fmus"
GEN_DIR = BUILD_DIR / "generated"
CMAKE_DIR = BUILD_DIR / "cmake"
VARS_DIR = BUILD_DIR / "variables"
VARIABLE_INPUTS = (
    MODELS_DIR / "variables.py",
    MODELS_DIR / "generate.py",
    REPO_DIR / "robust_core" / "params.py",
    REPO_DIR / "robust_core" / "robot" / "panda.py",
)

CODEGEN_FMUS = ("PandaImpedance", "MotionGenerator")
"""FMUs that compile in the C written by ``models.codegen_panda.generate``."""
CODEGEN_INPUTS = (
    MODELS_DIR / "codegen_panda.py",
    MODELS_DIR / "panda_symbolic.py",
    REPO_DIR / "robust_core" / "params.py",
    REPO_DIR / "robust_core" / "robot" / "panda.py",
)
SOURCE_SUFFIXES = (".c", ".h")
FMI_VERSIONS = (2, 3)
GLUE = {2: "fmi2Functions.c", 3: "fmi3Functions.c"}
"""The API file of each FMI version (common/); every other common/ file goes into both."""


def fmu_dir(out_dir: str | os.PathLike | None = None, fmi_version: int = 2) -> Path:
    """Folder of the FMI ``fmi_version`` archives: ``out_dir`` (default models/build/fmus/) for
    FMI 2.0, its ``fmi3/`` subfolder for FMI 3.0."""
    out = Path(out_dir).resolve() if out_dir is not None else DEFAULT_OUT_DIR
    return out if fmi_version == 2 else out / f"fmi{fmi_version}"


class BuildError(UserError):
    """An FMU failed to configure, compile or package; the message names it and holds the log."""


def _log(msg: str) -> None:
    print(f"robust build: {msg}", file=sys.stderr, flush=True)


def _codegen_available() -> bool:
    return importlib.util.find_spec("models.codegen_panda") is not None


def available_fmus() -> list[str]:
    """FMUs declared in models/variables.py with a model.c under models/fmu_src; the Panda
    ones only once ``models/codegen_panda.py`` exists (they cannot compile without it)."""
    from models.variables import FMU_NAMES

    names = []
    for d in sorted(SRC_DIR.iterdir()):
        if d.name not in FMU_NAMES or not (d / "model.c").is_file():
            continue
        if d.name in CODEGEN_FMUS and not _codegen_available():
            continue
        names.append(d.name)
    return names


def _sources(name: str) -> list[Path]:
    files = [SRC_DIR / "CMakeLists.txt", Path(__file__).resolve()] + [p for p in VARIABLE_INPUTS if p.is_file()]
    for folder in (SRC_DIR / "common", SRC_DIR / name):
        files += [p for p in folder.rglob("*") if p.suffix in SOURCE_SUFFIXES and p.is_file()]
    if name in CODEGEN_FMUS:
        files += [p for p in CODEGEN_INPUTS if p.is_file()]
    return files


def _newest(paths: Iterable[Path]) -> float:
    return max((p.stat().st_mtime for p in paths), default=0.0)


def _stale(fmu: Path, sources: list[Path]) -> bool:
    return not fmu.is_file() or fmu.stat().st_mtime < _newest(sources)


def _cmake_exe() -> str:
    # fmpy's dependency on the pip cmake puts one next to the interpreter; prefer it so the
    # build does not depend on PATH (it shadows the system cmake there anyway).
    candidate = Path(sys.executable).parent / "cmake"
    if candidate.is_file():
        return str(candidate)
    found = shutil.which("cmake")
    if not found:
        raise BuildError("cmake not found (pip install cmake, or install it on PATH)")
    return found


def _fmi_include_dir() -> Path:
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.origin:
        raise BuildError("fmpy is not installed: its c-code/ folder supplies the FMI 2.0 headers")
    return Path(spec.origin).parent / "c-code"


@contextmanager
def _locked() -> Iterator[None]:
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    with open(BUILD_DIR / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _run(cmd: list[str]) -> tuple[bool, str]:
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return proc.returncode == 0, proc.stdout


def _generate(force: bool = False) -> None:
    """Run the Panda code generator when its output is missing or older than its inputs (or when
    forced). It runs in a fresh interpreter, so the tool parameters it compiles in are the ones on
    disk now, not those a long-lived caller imported before an edit."""
    stamp = GEN_DIR / ".stamp"
    newest = _newest(p for p in CODEGEN_INPUTS if p.is_file())
    if not force and stamp.is_file() and stamp.stat().st_mtime >= newest:
        return
    _log(f"generating Panda C sources into {GEN_DIR}")
    if GEN_DIR.exists():
        shutil.rmtree(GEN_DIR)
    GEN_DIR.mkdir(parents=True)
    code = (
        "import sys; from models import codegen_panda; from robust_core.params import ToolParams; "
        "codegen_panda.generate(sys.argv[1], ToolParams())"
    )
    ok, log = _run([sys.executable, "-c", code, str(GEN_DIR)])
    if not ok:
        raise BuildError(f"models.codegen_panda.generate failed:\n{log}")
    stamp.write_text("")
    os.utime(stamp, (newest, newest))  # an input saved while the generator ran stays newer


def _generate_variables() -> None:
    """Write every FMU's modelDescription.xml and model_variables.[ch] from the declarations,
    in a fresh interpreter (the declarations on disk now, as for the Panda code generator);
    files whose text is unchanged keep their mtime, so CMake recompiles only what changed."""
    ok, log = _run([sys.executable, "-m", "models.generate", str(VARS_DIR)])
    if not ok:
        raise BuildError(f"models.generate failed to generate the FMU variables:\n{log}")


ZIP_DATE_TIME = (1980, 1, 1, 0, 0, 0)
"""Every archive member's timestamp (the earliest a zip can hold): with the members in a fixed
order and fixed attributes, two builds of the same sources give byte-identical ``.fmu`` files,
so an FMU can be pinned by its SHA-256."""


def _member(z: zipfile.ZipFile, arcname: str, data: bytes) -> None:
    info = zipfile.ZipInfo(arcname, date_time=ZIP_DATE_TIME)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = (0o100755 if arcname.endswith(".so") else 0o100644) << 16
    info.create_system = 3  # Unix, whatever the building machine
    z.writestr(info, data)


def _zip_fmu(name: str, so_path: Path, out: Path, fmi_version: int) -> Path:
    from models.generate import build_description_fmi3, with_source_files

    folders = [SRC_DIR / "common", SRC_DIR / name, VARS_DIR / name] + ([GEN_DIR] if name in CODEGEN_FMUS else [])
    other_glue = {g for v, g in GLUE.items() if v != fmi_version}
    sources = [
        p
        for folder in folders
        for p in sorted(folder.iterdir())
        if p.suffix in SOURCE_SUFFIXES and p.name not in other_glue
    ]
    compiled = [p.name for p in sources if p.suffix == ".c"]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        if fmi_version == 2:
            xml = (VARS_DIR / name / "modelDescription.xml").read_text()
            _member(z, "modelDescription.xml", with_source_files(xml, compiled).encode())
            _member(z, f"binaries/linux64/{name}.so", so_path.read_bytes())
        else:
            _member(z, "modelDescription.xml", (VARS_DIR / name / "modelDescription3.xml").read_bytes())
            _member(z, f"binaries/x86_64-linux/{name}.so", so_path.read_bytes())
            _member(z, "sources/buildDescription.xml", build_description_fmi3(name, compiled).encode())
        # the C it was compiled from, generated code included, so the archive is complete
        for p in sorted(sources, key=lambda p: p.name):
            _member(z, f"sources/{p.name}", p.read_bytes())
    return atomic_write_bytes(out / f"{name}.fmu", buf.getvalue())


def build_fmus(
    out_dir: str | os.PathLike | None = None,
    force: bool = False,
    names: Iterable[str] | None = None,
    strict: bool = True,
    fmi_version: int = 2,
    clean: bool = False,
) -> dict[str, Path]:
    """Build the FMI ``fmi_version`` (2 or 3) FMUs that are missing or stale into
    :func:`fmu_dir` (``out_dir``, default models/build/fmus/; FMI 3.0: its ``fmi3/`` subfolder).

    Returns name -> absolute path of every requested FMU that is up to date afterwards.
    ``names`` restricts the set (default: :func:`available_fmus`). With ``strict`` (default)
    a failing FMU raises :class:`BuildError` with its compiler log; otherwise the failure is
    reported on stderr, recorded in ``build_fmus.failures`` (name -> log) and the name left out.
    ``clean`` (implies ``force``) removes the CMake build folder and the generated Panda code
    first: a build from nothing but the sources.
    """
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"fmi_version must be one of {', '.join(map(str, FMI_VERSIONS))}, got {fmi_version!r}")
    out = fmu_dir(out_dir, fmi_version)
    wanted = _wanted(names)
    result: dict[str, Path] = {}
    failures: dict[str, str] = {}
    build_fmus.failures = failures
    force = force or clean
    with _locked():
        if clean:
            shutil.rmtree(CMAKE_DIR, ignore_errors=True)
            shutil.rmtree(GEN_DIR, ignore_errors=True)
        todo = [n for n in wanted if force or _stale(out / f"{n}.fmu", _sources(n))]
        snapshot = {n: _newest(_sources(n)) for n in todo}  # before anything reads the sources
        result.update({n: out / f"{n}.fmu" for n in wanted if n not in todo})
        if todo or not all((VARS_DIR / n / f"{n}_vr.h").is_file() for n in wanted):
            try:  # also for up-to-date FMUs whose generated headers are gone (C clients read them)
                _generate_variables()
            except BuildError as exc:
                failures.update({n: str(exc) for n in todo})
                todo = []
        todo, codegen = _generate_panda(todo, force, failures)
        todo = _configure(todo, codegen, failures)
        for n in todo:
            path = _compile(n, out, fmi_version, failures)
            if path is not None:
                os.utime(path, (snapshot[n], snapshot[n]))
                result[n] = path
                _log(f"wrote {path}")
    for n, log in failures.items():
        _log(f"{n} FAILED:\n{log[-4000:]}")
    if failures and strict:
        first = next(iter(failures))
        raise BuildError(f"FMU {first} failed to build:\n{failures[first][-4000:]}")
    return {n: result[n] for n in wanted if n in result}


def _wanted(names: Iterable[str] | None) -> list[str]:
    """The FMUs to build: ``names`` (each checked) or every available one."""
    available = available_fmus()
    wanted = list(available if names is None else names)
    for n in wanted:
        if n not in available:
            raise BuildError(
                f"no FMU {n}: none declared in models/variables.py with a model.c in {SRC_DIR / n}"
                + (" (or models/codegen_panda.py is missing)" if n in CODEGEN_FMUS else "")
            )
    return wanted


def _generate_panda(todo: list[str], force: bool, failures: dict[str, str]) -> tuple[list[str], list[str]]:
    """Run the Panda code generator if an FMU of ``todo`` compiles its C; (the FMUs still to
    build, those of them that compile the generated code). A failure names the FMUs it blocks."""
    codegen = [n for n in todo if n in CODEGEN_FMUS]
    if not codegen:
        return todo, codegen
    try:
        _generate(force)
    except Exception as exc:  # the generator's failure must name the FMUs it blocks
        failures.update({n: f"models.codegen_panda.generate failed: {exc}" for n in codegen})
        return [n for n in todo if n not in codegen], []
    return todo, codegen


def _configure(todo: list[str], codegen: list[str], failures: dict[str, str]) -> list[str]:
    """CMake's configure step for ``todo``; the FMUs still to build (none if it failed)."""
    if not todo:
        return todo
    cmd = [
        _cmake_exe(),
        "-S",
        str(SRC_DIR),
        "-B",
        str(CMAKE_DIR),
        f"-DFMI_INCLUDE_DIR={_fmi_include_dir()}",
        f"-DFMUS={';'.join(todo)}",
        f"-DVARS_DIR={VARS_DIR}",
        "-DCMAKE_BUILD_TYPE=Release",
    ]
    if codegen:
        cmd += [f"-DGEN_DIR={GEN_DIR}", f"-DCODEGEN_FMUS={';'.join(codegen)}"]
    else:
        cmd += ["-DGEN_DIR=", "-DCODEGEN_FMUS="]
    _log(f"configuring {', '.join(todo)}")
    ok, log = _run(cmd)
    if not ok:
        failures.update({n: f"cmake configure failed:\n{log}" for n in todo})
        return []
    return todo


def _compile(n: str, out: Path, fmi_version: int, failures: dict[str, str]) -> Path | None:
    """Compile FMU ``n`` for ``fmi_version`` and zip it into ``out``; None (and its log in
    ``failures``) if it did not compile."""
    _log(f"compiling {n} (FMI {fmi_version}.0)")
    target, bins = (n, "binaries") if fmi_version == 2 else (f"{n}_fmi{fmi_version}", f"binaries{fmi_version}")
    ok, log = _run([_cmake_exe(), "--build", str(CMAKE_DIR), "--target", target, "--parallel", "2"])
    if not ok:
        failures[n] = log
        return None
    return _zip_fmu(n, CMAKE_DIR / bins / n / f"{n}.so", out, fmi_version)


build_fmus.failures = {}
