"""Falsification over the body's motion: the motion as a bounded signal, searched like a parameter.

As in the ARCH-COMP falsification benchmarks and PSY-TaLiRo, the input signal is parametrised by
``control_points`` knots evenly spaced over the run, linear between them (``piecewise_linear_table``),
with the signal's bounds |dz| <= ``max_abs_m`` and |d dz/dt| <= ``max_rate_m_per_s``. The optimiser
searches the unit cube: knot i's raw value (2 u_i - 1) max_abs_m is clipped, in time order, into the
band the rate bound leaves after knot i - 1, so every point of the cube is an admissible signal
(a projection, not a penalty) and the box's corners are bang-bang signals at the rate limit.

Each candidate is a scenario file of its own (``cosim.scenarios.write_motion_variant``: the spec's
scenario with the candidate as its motion table, the built-in sine off), run through the sweep
engine; the counterexample is that file and its profile CSV, which ``robust scan --scenario FILE``
replays.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .methods import ask_batch, surrogate, unit_box_optimizer

__all__ = ["MotionSearchResult", "motion_table", "falsify_motion"]


@dataclass
class MotionSearchResult:
    requirement: str
    n_evaluations: int
    min_rho: float
    falsified: bool
    scenario_file: str | None
    """The worst candidate's scenario file (replayable with robust scan --scenario)."""
    knots_t_s: list[float] = field(default_factory=list)
    knots_dz_m: list[float] = field(default_factory=list)
    history: list[float] = field(default_factory=list)


def motion_table(u: np.ndarray, duration_s: float, max_abs_m: float, max_rate_m_per_s: float):
    """The admissible piecewise-linear profile of unit-cube point ``u`` (one entry per knot)."""
    from robust_core.scene.body_motion import piecewise_linear_table

    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    t = np.linspace(0.0, duration_s, u.size)
    step = max_rate_m_per_s * (t[1] - t[0]) * (1.0 - 1e-9)  # the margin keeps float rounding inside the bound
    dz = np.empty(u.size)
    for i, ui in enumerate(u):
        raw = (2.0 * ui - 1.0) * max_abs_m
        dz[i] = raw if i == 0 else float(np.clip(raw, dz[i - 1] - step, dz[i - 1] + step))
    return piecewise_linear_table(
        t, np.clip(dz, -max_abs_m, max_abs_m), max_abs_m=max_abs_m, max_rate_m_per_s=max_rate_m_per_s
    )


def falsify_motion(
    evaluate,
    scenario: str,
    name: str,
    folder: Path,
    *,
    duration_s: float,
    control_points: int,
    max_abs_m: float,
    max_rate_m_per_s: float,
    budget: int,
    optimizer: str = "CMA",
    seed: int = 0,
    batch: int = 2,
    point: dict | None = None,
) -> MotionSearchResult:
    """Minimise requirement ``name``'s ρ over admissible body motions of ``scenario``.

    ``evaluate(points, folder, keep, scenario=FILE)`` runs one point on a scenario file (the
    CosimEvaluator's call); ``point`` holds the uncertain parameters' values for every candidate
    (the nominal). The first candidates are the still body and the two alternating bang-bang
    corners; ``batch`` candidates run at a time."""
    from cosim.scenarios import write_motion_variant

    folder = Path(folder)
    seeds = [0.5 * np.ones(control_points), np.arange(control_points) % 2 * 1.0, 1.0 - np.arange(control_points) % 2]
    opt = unit_box_optimizer(optimizer, control_points, seeds, seed, budget, batch)
    best: tuple[float, str | None, object] = (math.inf, None, None)
    history: list[float] = []

    def run(i_c):
        i, cand = i_c
        table = motion_table(cand.value, duration_s, max_abs_m, max_rate_m_per_s)
        path = write_motion_variant(
            scenario, table, folder / "candidates" / f"c{i:04d}.toml", name=f"motion-candidate-{i}"
        )
        s = evaluate([dict(point or {})], folder / "runs" / f"c{i:04d}", True, scenario=str(path))[0]
        return (-math.inf if s.rho is None else s.rho[name]), str(path), table

    done = 0
    with ThreadPoolExecutor(max_workers=max(1, batch)) as threads:
        while done < budget:
            k = min(batch, budget - done)
            cands = ask_batch(opt, k, seeds)
            results = list(threads.map(run, zip(range(done, done + k), cands)))
            done += k
            for c, (rho, path, table) in zip(cands, results):
                history.append(rho)
                opt.tell(c, surrogate(rho))
                if rho < best[0] or best[1] is None:
                    best = (rho, path, table)
            if best[0] < 0:
                break
    rho, path, table = best
    return MotionSearchResult(
        name, done, rho, rho < 0, path, list(table.t_s) if table else [], list(table.dz_m) if table else [], history
    )
