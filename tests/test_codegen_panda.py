"""The generated C of the Panda's kinematics and dynamics against Pinocchio (independent code).

The C written by ``models.codegen_panda.generate`` is compiled here with the system C compiler
(-Wall -Wextra -Werror, as the FMUs are) and called through ctypes on 1000 random states inside
the joint limits; every quantity must agree with Pinocchio's own algorithms within 1e-9.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pinocchio as pin
import pytest

from models.codegen_panda import C_HEADER_NAME, C_SOURCE_NAME, generate
from robust_core.params import ToolParams
from robust_core.robot.panda import load_panda

N_STATES = 1000
TOL = 1e-9

_dp = ctypes.POINTER(ctypes.c_double)


def _compile(out_dir):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    paths = generate(out_dir / "gen", ToolParams())
    assert {p.name for p in paths} == {C_SOURCE_NAME, C_HEADER_NAME}
    lib = out_dir / "libpanda_dynamics.so"
    subprocess.run(
        [
            cc,
            "-O1",
            "-fPIC",
            "-shared",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-o",
            str(lib),
            str(out_dir / "gen" / C_SOURCE_NAME),
            "-lm",
        ],
        check=True,
    )
    return ctypes.CDLL(str(lib))


class _CFun:
    """Calls one CasADi-generated C function with numpy in/out buffers (column-major)."""

    def __init__(self, lib, name, out_shapes):
        self.f = getattr(lib, name)
        self.f.restype = ctypes.c_int
        self.out_shapes = out_shapes
        n_w = ctypes.c_longlong()
        dummy = ctypes.c_longlong()
        getattr(lib, f"{name}_work")(ctypes.byref(dummy), ctypes.byref(dummy), ctypes.byref(dummy), ctypes.byref(n_w))
        self.w = np.zeros(max(n_w.value, 1))
        self.iw = (ctypes.c_longlong * 1)()

    def __call__(self, *inputs):
        ins = [np.ascontiguousarray(x, dtype=float) for x in inputs]
        outs = [np.zeros(int(np.prod(s))) for s in self.out_shapes]
        arg = (_dp * len(ins))(*[x.ctypes.data_as(_dp) for x in ins])
        res = (_dp * len(outs))(*[x.ctypes.data_as(_dp) for x in outs])
        assert self.f(arg, res, self.iw, self.w.ctypes.data_as(_dp), 0) == 0
        return [o.reshape(s[::-1]).T if len(s) == 2 else o for o, s in zip(outs, self.out_shapes)]


@pytest.fixture(scope="module")
def clib(tmp_path_factory):
    return _compile(tmp_path_factory.mktemp("codegen"))


@pytest.mark.slow
def test_generated_c_matches_pinocchio(clib):
    panda = load_panda(ToolParams())
    model, data = panda.model, panda.data
    fk = _CFun(clib, "panda_fk", [(3,), (3, 3), (4, 4)])
    jac = _CFun(clib, "panda_jac", [(6, 7), (6, 7)])
    mass = _CFun(clib, "panda_M", [(7, 7)])
    cor = _CFun(clib, "panda_coriolis", [(7,)])
    grav = _CFun(clib, "panda_g", [(7,)])
    aba = _CFun(clib, "panda_aba", [(7,)])
    ctrl = _CFun(clib, "panda_ctrl", [(3,), (3, 3), (6, 7), (6, 7), (7, 7), (7,), (7,)])
    fkjac = _CFun(clib, "panda_fkjac", [(3,), (3, 3), (6, 7)])

    rng = np.random.default_rng(12345)
    worst: dict[str, float] = {}
    for _ in range(N_STATES):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        dq = rng.uniform(-1.0, 1.0, 7) * model.velocityLimit
        tau = rng.uniform(-1.0, 1.0, 7) * model.effortLimit

        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        T_U = data.oMf[panda.probe_id]
        T_F = data.oMf[panda.flange_id].homogeneous
        J_U = pin.computeFrameJacobian(model, data, q, panda.probe_id, pin.LOCAL)
        J_W = pin.computeFrameJacobian(model, data, q, panda.probe_id, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.computeGeneralizedGravity(model, data, q)
        c = pin.rnea(model, data, q, dq, np.zeros(7)) - g
        ddq = pin.aba(model, data, q, dq, tau)

        p_c, R_c, TF_c = fk(q)
        JU_c, JW_c = jac(q)
        got = {
            "fk.p": (p_c, T_U.translation),
            "fk.R": (R_c, T_U.rotation),
            "fk.T_B_F": (TF_c, T_F),
            "J_U": (JU_c, J_U),
            "J_W": (JW_c, J_W),
            "M": (mass(q)[0], M),
            "C dq": (cor(q, dq)[0], c),
            "g": (grav(q)[0], g),
        }
        for name, (a, b) in got.items():
            worst[name] = max(worst.get(name, 0.0), float(np.max(np.abs(a - b))))
        # ddq scales with M^-1 (up to ~1e3 rad/s^2 here): compare relative to its size.
        worst["aba (rel)"] = max(
            worst.get("aba (rel)", 0.0), float(np.max(np.abs(aba(q, dq, tau)[0] - ddq)) / max(1.0, np.max(np.abs(ddq))))
        )
        for name, a, b in zip(
            ["ctrl.p", "ctrl.R", "ctrl.J_U", "ctrl.J_W", "ctrl.M", "ctrl.C dq", "ctrl.g"],
            ctrl(q, dq),
            [T_U.translation, T_U.rotation, J_U, J_W, M, c, g],
        ):
            worst[name] = max(worst.get(name, 0.0), float(np.max(np.abs(a - b))))
        for name, a, b in zip(["fkjac.p", "fkjac.R", "fkjac.J_W"], fkjac(q), [T_U.translation, T_U.rotation, J_W]):
            worst[name] = max(worst.get(name, 0.0), float(np.max(np.abs(a - b))))
    print("worst |C - Pinocchio|:", {k: f"{v:.1e}" for k, v in worst.items()})
    q_min, q_max = _CFun(clib, "panda_limits", [(7,), (7,)])()
    worst["limits"] = float(
        max(np.max(np.abs(q_min - model.lowerPositionLimit)), np.max(np.abs(q_max - model.upperPositionLimit)))
    )
    bad = {k: v for k, v in worst.items() if not v < TOL}
    assert not bad, f"generated C differs from Pinocchio by more than {TOL}: {bad}"


def test_tool_parameters_reach_the_generated_code(clib, tmp_path):
    """A heavier tool changes gravity torques exactly as Pinocchio says (not baked-in numbers)."""
    heavy = ToolParams(mass_kg=2.0)
    cc = shutil.which("cc") or shutil.which("gcc")
    generate(tmp_path / "gen", heavy)
    lib_path = tmp_path / "libheavy.so"
    subprocess.run(
        [cc, "-O0", "-fPIC", "-shared", "-o", str(lib_path), str(tmp_path / "gen" / C_SOURCE_NAME), "-lm"], check=True
    )
    heavy_g = _CFun(ctypes.CDLL(str(lib_path)), "panda_g", [(7,)])
    light_g = _CFun(clib, "panda_g", [(7,)])
    q = np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.7])
    ph = load_panda(heavy)
    expect = pin.computeGeneralizedGravity(ph.model, ph.data, q)
    assert np.max(np.abs(heavy_g(q)[0] - expect)) < TOL
    assert np.max(np.abs(heavy_g(q)[0] - light_g(q)[0])) > 0.5  # 1.45 kg more at ~0.5 m lever
