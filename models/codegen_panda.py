"""C code of the Panda's kinematics and dynamics, generated at build time with CasADi.

The expressions are those of ``models.panda_symbolic`` (the one symbolic Panda, which the
analysis linearises too); CasADi's CodeGenerator writes them as plain C (no derivatives), which
the PandaImpedance and MotionGenerator FMUs compile in. ``tests/test_codegen_panda.py`` compares
the compiled C with Pinocchio.

Generated C functions (CasADi calling convention ``int NAME(const double **arg, double **res,
long long *iw, double *w, int mem)``; all matrices column-major):

``panda_fk(q) -> p_B_U (3), R_B_U (3x3), T_B_F (4x4)``
    probe frame U and flange F in the base B.
``panda_jac(q) -> J_U (6x7), J_W (6x7)``
    probe Jacobian, twist [v; ω] in U (Pinocchio LOCAL) and, at the probe origin, in B
    (LOCAL_WORLD_ALIGNED).
``panda_fkjac(q) -> p_B_U, R_B_U, J_W``
    the probe pose and its base-aligned Jacobian in one call (the IK of the MotionGenerator;
    the same expressions as panda_fk and panda_jac, the joints' sines and cosines shared).
``panda_M(q) -> M (7x7)``  joint-space inertia (CRBA, full symmetric, kg m^2).
``panda_coriolis(q, dq) -> C(q,dq) dq (7)``  RNEA with zero gravity and zero acceleration (Nm).
``panda_g(q) -> g (7)``  gravity torque (RNEA at rest, Nm).
``panda_aba(q, dq, tau) -> ddq (7)``  forward dynamics with gravity (ABA, rad/s^2).
``panda_ctrl(q, dq) -> p_B_U, R_B_U, J_U, J_W, M, C dq, g``
    everything the impedance controller needs in one call, sharing subexpressions.
``panda_limits() -> q_min (7), q_max (7)``  joint position limits of the URDF (rad).
``panda_friction(dq) -> tau_f (7)``  joint friction of Gaz et al. 2019 (Nm), the table of
    ``robust_core.params.GAZ_FRICTION_*``: φ1/(1+exp(-φ2 (q̇+φ3))) - φ1/(1+exp(-φ2 φ3)).
``panda_impedance(J_U, p_B_U, R_B_U, q, dq, Cdq, p_ref, q_ref, Kc, Kd, q_ns, k_ns) -> tau_r (7)``
    the impedance law of eqs. (6)-(8) before the robot's limits (models.panda_symbolic:
    the same expression the analysis linearises).
``panda_tool() -> mass (1), com_F (3)``  the tool's mass (kg) and COM in F (m) compiled in
    (the real tool; the robot's own tool model differs from it by run-time parameters).
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from robust_core.io.atomic import atomic_write_text
from robust_core.params import ToolParams

from .panda_symbolic import GRAVITY_M_PER_S2, NULLSPACE_REGULARISATION, impedance_law_function, panda_expressions

__all__ = ["generate", "build_functions", "C_SOURCE_NAME", "C_HEADER_NAME"]

C_SOURCE_NAME = "panda_dynamics.c"
C_HEADER_NAME = "panda_dynamics.h"


def build_functions(tool: ToolParams | None = None) -> list[ca.Function]:
    """The CasADi Functions (SX) that ``generate`` writes as C, on the one symbolic Panda of
    ``models.panda_symbolic`` (see the module docstring)."""
    tool = tool or ToolParams()
    x = panda_expressions(tool)
    q, dq, tau = x.q, x.dq, x.tau
    return [
        ca.Function("panda_fk", [q], [x.p_B_U, x.R_B_U, x.T_B_F], ["q"], ["p_B_U", "R_B_U", "T_B_F"]),
        ca.Function("panda_jac", [q], [x.J_U, x.J_W], ["q"], ["J_U", "J_W"]),
        ca.Function("panda_fkjac", [q], [x.p_B_U, x.R_B_U, x.J_W], ["q"], ["p_B_U", "R_B_U", "J_W"]),
        ca.Function("panda_M", [q], [x.M], ["q"], ["M"]),
        ca.Function("panda_coriolis", [q, dq], [x.Cdq], ["q", "dq"], ["Cdq"]),
        ca.Function("panda_g", [q], [x.g], ["q"], ["g"]),
        ca.Function("panda_aba", [q, dq, tau], [x.ddq], ["q", "dq", "tau"], ["ddq"]),
        ca.Function(
            "panda_ctrl",
            [q, dq],
            [x.p_B_U, x.R_B_U, x.J_U, x.J_W, x.M, x.Cdq, x.g],
            ["q", "dq"],
            ["p_B_U", "R_B_U", "J_U", "J_W", "M", "Cdq", "g"],
        ),
        ca.Function("panda_limits", [], [ca.SX(x.q_min), ca.SX(x.q_max)], [], ["q_min", "q_max"]),
        ca.Function("panda_friction", [dq], [x.tau_f], ["dq"], ["tau_f"]),
        ca.Function(
            "panda_tool", [], [ca.SX(tool.mass_kg), ca.SX(np.asarray(tool.com_F_m, dtype=float))], [], ["mass", "com_F"]
        ),
        impedance_law_function(),
    ]


def generate(out_dir: str | Path, tool: ToolParams | None = None) -> list[Path]:
    """Write ``panda_dynamics.c`` and ``panda_dynamics.h`` into ``out_dir`` (created) for the
    Panda with ``tool``; returns their paths. Called by ``models/build.py`` at build time."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    funcs = build_functions(tool)
    stem = Path(C_SOURCE_NAME).stem
    cg = ca.CodeGenerator(stem, {"with_header": True, "with_export": False, "casadi_int": "long long"})
    for fn in funcs:
        cg.add(fn)
    tmp = out_dir / f".{stem}.gen"
    tmp.mkdir(exist_ok=True)
    cg.generate(str(tmp) + "/")
    paths = []
    for name in (C_SOURCE_NAME, C_HEADER_NAME):
        text = (tmp / name).read_text()
        if name.endswith(".c"):
            # -Wall -Wextra -Werror: CasADi's helpers leave some arguments (mem, iw, w) unused.
            text = (
                '#if defined(__GNUC__)\n#pragma GCC diagnostic ignored "-Wunused-parameter"\n'
                '#pragma GCC diagnostic ignored "-Wunused-function"\n#endif\n'
            ) + text
        else:
            text += (
                f"\n/* gravity the model was generated with (m/s^2), models/panda_symbolic.py */\n"
                f"#define PANDA_GRAVITY_M_PER_S2 {GRAVITY_M_PER_S2!r}\n"
                f"/* diagonal floor of J_U J_U^T in the nullspace projector, models/panda_symbolic.py */\n"
                f"#define PANDA_NULLSPACE_REGULARISATION {NULLSPACE_REGULARISATION!r}\n"
            )
        paths.append(atomic_write_text(out_dir / name, text))
        (tmp / name).unlink()
    tmp.rmdir()
    return paths


if __name__ == "__main__":  # pragma: no cover - manual use: python -m models.codegen_panda DIR
    import sys

    for p in generate(sys.argv[1] if len(sys.argv) > 1 else "models/generated"):
        print(p)
