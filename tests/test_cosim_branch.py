"""Branching from a saved system state (cosim.branch): a tissue Monte Carlo whose samples share
the approach phase gives, sample by sample, the record of a fresh run with that tissue, bit for
bit, on both FMI versions."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.branch import first_contact_time, run_branches
from cosim.master import Master, MasterOptions
from cosim.run import prepare_scenario
from cosim.system import read_system

H = 2e-3
T_END = 2.2
RECORD = [("Contact", "F"), ("Panda", "q"), ("Motion", "p_ref")]
SAMPLES = [{"k": 450.0, "c": 5.0}, {"k": 1300.0, "mu": 0.3}]


def _fresh(tmp, fmus, values):
    keys = {
        "k": "contact.tissue_stiffness_N_per_m",
        "c": "contact.tissue_damping_N_s_per_m",
        "mu": "contact.friction_coefficient",
    }
    prep = prepare_scenario("flat-press", tmp, {keys[n]: x for n, x in values.items()}, h=H, duration=T_END, fmus=fmus)
    spec = read_system(prep.ssp)
    try:
        with Master(spec, MasterOptions(record=RECORD)) as m:
            return m.run()
    finally:
        spec.cleanup()


@pytest.mark.parametrize("version", (2, 3))
def test_branches_equal_fresh_runs_bit_for_bit(fmu_sets, version, tmp_path):
    fmus = fmu_sets[version]
    base = prepare_scenario("flat-press", tmp_path / "base", h=H, duration=T_END, fmus=fmus)
    spec = read_system(base.ssp)
    try:
        t_b = first_contact_time(spec)
        assert 0.5 < t_b < T_END - 0.5
        branches = run_branches(spec, t_b, [{"Contact": s} for s in SAMPLES], MasterOptions(record=RECORD))
    finally:
        spec.cleanup()
    forces = []
    for i, (sample, got) in enumerate(zip(SAMPLES, branches)):
        want = _fresh(tmp_path / f"fresh{i}", fmus, sample)
        k0 = int(round(t_b / H))
        assert got.t[0] == pytest.approx(t_b, abs=1e-12) and len(got.t) == len(want.t) - k0
        for key in got.data:
            assert np.array_equal(got.data[key], want.data[key][k0:]), key
        forces.append(got.data["Contact.F"][-1, 2])
    assert abs(forces[0] - forces[1]) > 0.1  # the samples differ after the branch: the tissue acted


def test_only_tunable_parameters_are_set_between_steps(fmus, tmp_path):
    from robust_core.errors import UserError

    spec = read_system(prepare_scenario("flat-press", tmp_path, h=H, duration=0.1, fmus=fmus).ssp)
    try:
        with Master(spec) as m:
            with pytest.raises(UserError, match="Contact.n_samples is not a tunable parameter"):
                m.set_tunable("Contact", {"n_samples": 4})
    finally:
        spec.cleanup()
