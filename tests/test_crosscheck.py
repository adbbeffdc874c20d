"""The cross-check folder (models/crosscheck.py, ``robust crosscheck``): the files the FMI
Cross-Check rules ask for, for both FMI versions, and each reference result against an
independent computation: PhantomContact against k d + c d', PandaImpedance against the
spring of eq. (6), MotionGenerator against Pinocchio's FK(q0); FMI 2.0 and 3.0 references alike."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.util import read_csv, read_ref_opt_file

from models.crosscheck import CASES, case_dir
from models.variables import QUAT_READY
from robust_core.geometry.frames import R_from_quat
from robust_core.params import SimParams


@pytest.fixture(scope="module")
def folder(tmp_path_factory, fmus, fmus3):
    from robust_cli.main import main

    out = tmp_path_factory.mktemp("crosscheck")
    assert main(["crosscheck", "--out", str(out)]) == 0
    return out


def _case(folder, v, model):
    d = case_dir(folder, v, model)
    return read_csv(str(d / f"{model}_in.csv")), read_csv(str(d / f"{model}_ref.csv")), d


@pytest.mark.slow
@pytest.mark.parametrize("v", (2, 3))
@pytest.mark.parametrize("model", sorted(CASES))
def test_every_case_has_the_cross_check_files(folder, v, model):
    from fmpy import read_model_description

    inp, ref, d = _case(folder, v, model)
    assert {p.name for p in d.iterdir()} == {
        f"{model}.fmu",
        f"{model}_in.csv",
        f"{model}_ref.csv",
        f"{model}_ref.opt",
        "README.md",
    }
    opt = read_ref_opt_file(str(d / f"{model}_ref.opt"))
    assert opt["StopTime"] == CASES[model][0] and opt["StepSize"] == 1e-3
    assert len(ref) == len(inp) == int(round(opt["StopTime"] / opt["StepSize"])) + 1
    md = read_model_description(str(d / f"{model}.fmu"))
    assert md.fmiVersion.startswith(str(v))
    assert set(inp.dtype.names) - {"time"} == {x.name for x in md.modelVariables if x.causality == "input"}


def test_phantom_contact_reference_is_k_d_plus_c_ddot(folder):
    """Outputs read after the step from t_n to t_n+1 are those of the inputs held over it."""
    p = SimParams().contact
    inp, ref, _ = _case(folder, 2, "PhantomContact")
    d = -inp["p[3]"]
    expected = np.where(d > 0, p.tissue_stiffness_N_per_m * d + p.tissue_damping_N_s_per_m * -inp["v[3]"], 0.0)
    assert np.abs(ref["F_normal"][1:] - expected[:-1]).max() < 1e-9
    assert np.abs(ref["F[3]"][1:] - expected[:-1]).max() < 1e-9
    assert ref["F_normal"][-1] > 1.0 and (ref["F_normal"][1:] == 0).sum() > 100  # touched, after a gap


def test_panda_reference_settles_at_the_impedance_spring(folder):
    inp, ref, _ = _case(folder, 2, "PandaImpedance")
    R = R_from_quat(np.array(QUAT_READY))
    K = np.diag(SimParams().impedance.Kc[:3])
    F = np.array([inp["F_ext[1]"][-1], inp["F_ext[2]"][-1], inp["F_ext[3]"][-1]])
    expected = R @ np.linalg.solve(K, R.T @ F)
    p = np.array([ref[f"p[{i}]"] for i in (1, 2, 3)]).T
    moved = p[-1] - p[0]
    assert np.linalg.norm(expected) > 0.01
    assert np.linalg.norm(moved - expected) < 1e-3 * np.linalg.norm(expected)
    q = np.array([ref[f"quat[{i}]"] for i in (1, 2, 3, 4)]).T  # sign continuous, unit
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0.99) and np.allclose(np.linalg.norm(q, axis=1), 1)


def test_motion_reference_is_fk_of_q0(folder):
    from robust_core.geometry.frames import quat_from_R
    from robust_core.robot.panda import Q_READY, load_panda

    _, ref, _ = _case(folder, 2, "MotionGenerator")
    T = load_panda(SimParams().tool).fk(np.asarray(Q_READY, dtype=float), "probe")
    p = np.array([ref[f"p_ref[{i}]"] for i in (1, 2, 3)]).T
    q = np.array([ref[f"q_ref[{i}]"] for i in (1, 2, 3, 4)]).T
    assert np.abs(p - T[:3, 3]).max() < 1e-9
    q_fk = quat_from_R(T[:3, :3])
    assert np.abs(np.abs(q @ q_fk) - 1.0).max() < 1e-9


@pytest.mark.parametrize("model", sorted(CASES))
def test_fmi2_and_fmi3_references_agree(folder, model):
    _, a, _ = _case(folder, 2, model)
    _, b, _ = _case(folder, 3, model)
    for col in a.dtype.names:
        assert np.abs(a[col] - b[col]).max() <= 1e-12, col


def test_the_folder_passes_the_cross_check_repository_validator(folder):
    """fmpy's validate_vendor_repo (what the fmi-cross-check repository runs on a submission)
    finds every case under fmus/ and no problem in the FMI 2.0 ones (it skips FMI versions the
    rules do not name); its per-FMU check passes the FMI 3.0 ones too; every CSV is at most
    1 MB (rule 10)."""
    from fmpy.cross_check.validate_vendor_repo import validate_repo, validate_test_fmu

    n_fmus, n_results, problems = validate_repo(str(folder))
    assert problems == [] and n_fmus == 2 * len(CASES) and n_results == 0
    for model in CASES:
        assert validate_test_fmu(str(case_dir(folder, 3, model))) == []
    sizes = [p.stat().st_size for p in folder.rglob("*.csv")]
    assert len(sizes) == 4 * len(CASES) and max(sizes) <= 1_000_000
