"""Which effect of the robot's chain widens the force spread? (issue 11; a measurement, not a test)

Runs the paper's four static scans and six moving runs (cosim.studies' STATIC_SCENARIOS and
MOVING_RUNS) for each configuration of robust_core.params.RobotParams below, and pools the
in-contact |F_zU| of the scanning windows as the paper does, for the force the robot REPORTS
(its torque-sensor estimate) and the TRUE contact force. Nothing is fitted; k_t stays at its
calibrated default. Also prints the map from a joint-torque-sensor bias (std per joint) to the
reported-force bias along z_U at the first pose of each static surface (R^T pinv(J^T), Pinocchio).

    PYTHONPATH=. python benchmarks/fidelity_effects.py --out /tmp/fidelity [--configs ideal,all]

Writes OUT/fidelity_effects.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from cosim.metrics import scan_force_samples
from cosim.recorder import load_results
from cosim.run import run_scenario
from cosim.studies import MOVING_RUNS, STATIC_SCENARIOS
from robust_core.paper_values import PAPER

IDEAL = {"robot.torque_delay_ticks": 0, "robot.friction_scale": 0.0, "robot.force_estimate": "ideal"}
BIAS_DRAWS = [tuple(float(b) for b in np.random.default_rng(seed).normal(0.0, 0.25, 7)) for seed in (1, 2, 3)]
"""Three draws of the sensor offsets from their MC distribution N(0, 0.25 Nm) per joint (seeds 1-3)."""
BIAS_DRAW = BIAS_DRAWS[0]
TOOL_ERROR = {"robot.tool_mass_error_kg": 0.055, "robot.tool_com_error_m": (0.01, 0.01, 0.01)}
"""A tool model 10 % heavier and its COM 1 cm off per axis (one sigma of the MC distributions)."""

CONFIGS: dict[str, dict] = {
    "ideal": IDEAL,
    "delay": {**IDEAL, "robot.torque_delay_ticks": 1},
    "friction": {**IDEAL, "robot.friction_scale": 1.0},
    "sensors": {**IDEAL, "robot.force_estimate": "torque-sensors"},
    "defaults": {},
    "defaults+bias1": {"robot.torque_sensor_bias_Nm": BIAS_DRAWS[0]},
    "defaults+bias2": {"robot.torque_sensor_bias_Nm": BIAS_DRAWS[1]},
    "defaults+bias3": {"robot.torque_sensor_bias_Nm": BIAS_DRAWS[2]},
    "motor-friction": {"robot.friction_link_side": False},
    "motor-friction+bias1": {"robot.friction_link_side": False, "robot.torque_sensor_bias_Nm": BIAS_DRAWS[0]},
    "defaults+tool": dict(TOOL_ERROR),
    "all": {
        "robot.torque_sensor_bias_Nm": BIAS_DRAW,
        **TOOL_ERROR,
        "robot.torque_sensor_noise_Nm": 0.1,
        "robot.torque_sensor_resolution_Nm": 0.02,
    },
    "bias1+zeroed": {"robot.torque_sensor_bias_Nm": BIAS_DRAWS[0], "robot.force_offset_removed": True},
    "bias2+zeroed": {"robot.torque_sensor_bias_Nm": BIAS_DRAWS[1], "robot.force_offset_removed": True},
    "tool+zeroed": {**TOOL_ERROR, "robot.force_offset_removed": True},
    "all+zeroed": {
        "robot.torque_sensor_bias_Nm": BIAS_DRAW,
        **TOOL_ERROR,
        "robot.torque_sensor_noise_Nm": 0.1,
        "robot.torque_sensor_resolution_Nm": 0.02,
        "robot.force_offset_removed": True,
    },
    "all-motor-friction": {
        "robot.friction_link_side": False,
        "robot.torque_sensor_bias_Nm": BIAS_DRAW,
        **TOOL_ERROR,
        "robot.torque_sensor_noise_Nm": 0.1,
        "robot.torque_sensor_resolution_Nm": 0.02,
    },
}


def _forces(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    arrays, _ = load_results(run_dir)
    data = {k: v for k, v in arrays.items() if "." in k}
    n_poses = len((run_dir / "path.csv").read_text().strip().splitlines()) - 1
    return scan_force_samples(data, n_poses), scan_force_samples(data, n_poses, true=True)


def _stats(x: np.ndarray) -> dict:
    return {
        "mean_N": float(x.mean()),
        "std_N": float(x.std()),
        "min_N": float(x.min()),
        "max_N": float(x.max()),
        "n": int(x.size),
    }


def measure(out: Path, values: dict) -> dict:
    res: dict = {"static": {}, "moving": {}}
    rep, tru = [], []
    for name in STATIC_SCENARIOS:
        r, t = _forces_of(out / name, name, values)
        rep.append(r)
        tru.append(t)
        res["static"][name] = {
            "reported_mean_N": float(r.mean()),
            "true_mean_N": float(t.mean()),
            "reported_std_N": float(r.std()),
            "true_std_N": float(t.std()),
        }
    res["static_pooled"] = {"reported": _stats(np.concatenate(rep)), "true": _stats(np.concatenate(tru))}
    for which, runs in (("chest", [r for r in MOVING_RUNS if r[0] == "moving-chest"]), ("all6", MOVING_RUNS)):
        rep, tru = [], []
        for name, phase in runs:
            r, t = _forces_of(out / f"{name}-phase{phase:.2f}", name, {**values, "contact.motion_phase_rad": phase})
            rep.append(r)
            tru.append(t)
        res["moving"][which] = {"reported": _stats(np.concatenate(rep)), "true": _stats(np.concatenate(tru))}
    return res


def _forces_of(d: Path, name: str, values: dict):
    if not (d / "results.npz").is_file():
        run_scenario(name, d, values)
    return _forces(d)


def bias_map() -> dict:
    """Std of the reported F_zU per unit joint-bias std (N per Nm), at each static surface's first pose."""
    from analysis.poses import scan_pose
    from robust_core.robot.panda import load_panda

    panda = load_panda()
    out = {}
    for region in ("neck", "chest", "clavicle", "sternum"):
        q = scan_pose(region).q_rad
        J = panda.jacobian_probe_world(q)
        R = panda.fk(q)[:3, :3]
        row = (R.T @ np.linalg.pinv(J.T)[:3])[2]
        out[region] = float(np.linalg.norm(row))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--configs", default=",".join(CONFIGS))
    args = ap.parse_args(argv)
    names = [c.strip() for c in args.configs.split(",") if c.strip()]
    bad = [n for n in names if n not in CONFIGS]
    if bad:
        print(f"error: unknown config(s) {bad}; available: {', '.join(CONFIGS)}", file=sys.stderr)
        return 2
    res = {
        "paper": {
            "static_std_N": PAPER["static_mean_force_N"].spread,
            "static_mean_N": PAPER["static_mean_force_N"].value,
            "moving_mean_N": PAPER["moving_mean_force_N"].value,
            "moving_std_N": PAPER["moving_mean_force_N"].spread,
            "moving_min_N": PAPER["moving_min_force_N"].value,
        },
        "bias_draws_Nm": BIAS_DRAWS,
        "bias_to_Fz_std_N_per_Nm": bias_map(),
        "configs": {},
    }
    for n in names:
        t0 = time.perf_counter()
        res["configs"][n] = {"values": {k: v for k, v in CONFIGS[n].items()}, **measure(args.out / n, CONFIGS[n])}
        res["configs"][n]["wall_time_s"] = time.perf_counter() - t0
        s, m = res["configs"][n]["static_pooled"], res["configs"][n]["moving"]["all6"]
        print(
            f"{n:14s} static rep {s['reported']['mean_N']:.2f}±{s['reported']['std_N']:.2f} true "
            f"{s['true']['mean_N']:.2f}±{s['true']['std_N']:.2f} | moving rep {m['reported']['mean_N']:.2f}±"
            f"{m['reported']['std_N']:.2f} min {m['reported']['min_N']:.2f} true {m['true']['mean_N']:.2f}±"
            f"{m['true']['std_N']:.2f} min {m['true']['min_N']:.2f}",
            file=sys.stderr,
            flush=True,
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fidelity_effects.json").write_text(json.dumps(res, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
