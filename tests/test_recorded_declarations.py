"""What a scan records and the STL signals' units come from the FMU variable declarations
(issue 26, item 1): RECORD_VARS from models.variables.RECORDED, each signal's unit from the output
it reads. Checked against the files' order as it was before the lists were generated, against the
built FMUs' modelDescription.xml (what the FMU itself declares, read with fmpy), and against the
physical kind of each signal (a penetration is a length, a force is in newtons)."""

from __future__ import annotations

import pytest

from cosim.run import RECORD_VARS
from cosim.system import COMPONENTS
from models import variables
from robust_core.errors import UserError
from verify.signals import SIGNALS

# RECORD_VARS as it was written by hand before it was generated (cosim/run.py at 41aaadb): the
# order results.npz, the benchmarks and tests/test_fmu_reference.py read
RECORD_VARS_BEFORE = [
    ("Panda", "p"),
    ("Panda", "quat"),
    ("Panda", "v"),
    ("Panda", "w"),
    ("Panda", "q"),
    ("Panda", "F_meas"),
    ("Panda", "F_true"),
    ("Motion", "p_ref"),
    ("Motion", "q_ref"),
    ("Motion", "index"),
    ("Motion", "done"),
    ("Motion", "e_xy"),
    ("Contact", "F"),
    ("Contact", "penetration"),
    ("Contact", "contact_fraction"),
    ("Contact", "contact_first"),
    ("Contact", "contact_last"),
    ("Contact", "surface_offset"),
    ("Contact", "F_normal"),
]
# and what was recorded since, after the outputs of its FMU: the observation branches' reported
# z_U force (tests/test_observation_branches.py)
RECORD_VARS_NOW = RECORD_VARS_BEFORE[:7] + [("Panda", "F_zU_obs")] + RECORD_VARS_BEFORE[7:]

# the physical kind of each signal, independent of any declaration: forces in N, lengths in m, a
# share of columns dimensionless, a truth value bool
SIGNAL_KIND = {
    "F_zU": "N",
    "F_true": "N",
    "contact": "bool",
    "face_contact": "1",
    "penetration": "m",
    "tracking_error": "m",
    "body_offset": "m",
}


def test_record_vars_keep_the_order_of_the_files():
    assert RECORD_VARS == RECORD_VARS_NOW


def test_every_recorded_name_is_an_output_the_built_fmu_declares(fmus):
    from fmpy import read_model_description

    outputs = {}
    for fmu in variables.FMU_NAMES:
        md = read_model_description(str(fmus[fmu]))
        outputs[fmu] = {v.name.split("[")[0] for v in md.modelVariables if v.causality == "output"}
    for component, name in RECORD_VARS:
        assert name in outputs[COMPONENTS[component]], (component, name)
    assert [(f, v.name) for f, v in variables.recorded_outputs()] == [(COMPONENTS[c], n) for c, n in RECORD_VARS_NOW]


def test_a_recorded_name_that_is_not_an_output_is_one_clear_error(monkeypatch):
    monkeypatch.setitem(variables.RECORDED, "MotionGenerator", ("p_ref", "path_file"))
    with pytest.raises(UserError, match=r"RECORDED\['MotionGenerator'\]: 'path_file' is a parameter, not an output"):
        variables.recorded_outputs()
    monkeypatch.setitem(variables.RECORDED, "MotionGenerator", ("p_reff",))
    with pytest.raises(UserError, match="'p_reff' is no such variable of MotionGenerator"):
        variables.recorded_outputs()


def test_each_signal_has_the_unit_of_its_physical_kind():
    assert {n: s.unit for n, s in SIGNALS.items()} == SIGNAL_KIND


def test_each_signal_unit_equals_the_unit_its_source_output_declares_in_the_fmu(fmus):
    from fmpy import read_model_description

    sourced = [s for s in SIGNALS.values() if s.source]
    assert {s.name for s in SIGNALS.values()} - {s.name for s in sourced} == {"contact"}  # the truth value
    for s in sourced:
        component, _, scalar = s.source.partition(".")
        md = read_model_description(str(fmus[COMPONENTS[component]]))
        (var,) = [v for v in md.modelVariables if v.name == scalar]
        assert var.causality == "output", s.name
        assert (component, scalar.split("[")[0]) in RECORD_VARS, s.name  # a signal reads what is recorded
        assert var.unit == s.unit, s.name


def test_declared_unit_names_a_missing_unit_or_variable():
    assert variables.declared_unit("PandaImpedance", "F_meas[4]") == "N.m"  # the torque part of the wrench
    with pytest.raises(UserError, match=r"PandaImpedance.quat\[1\]: declared without a unit"):
        variables.declared_unit("PandaImpedance", "quat[1]")
    with pytest.raises(UserError, match="PhantomContact declares no variable 'F_meas'"):
        variables.declared_unit("PhantomContact", "F_meas")
