"""Runs that share a prefix: simulate the common part once, save every FMU's state
(canGetAndSetFMUstate, FMI 2.0 and 3.0), and branch each sample from it.

A Monte Carlo over the tissue (stiffness, damping, friction: tunable parameters of
PhantomContact) is the case: until the probe first touches the skin those parameters cannot
act (every contact force is zero while the face is clear), so the approach phase is the same
for every sample and is simulated once. Each branch restores the saved state, sets its
sample's parameters and runs on; its record is bit for bit that of a fresh run with the same
parameters (tests/test_cosim_branch.py), at the cost of the part after the branch point only
(benchmarks/bench_fmu_state.py).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from robust_core.errors import UserError

from .master import Master, MasterOptions, RunResult
from .system import SystemSpec

__all__ = ["first_contact_time", "run_branches"]


def first_contact_time(
    spec: SystemSpec, options: MasterOptions | None = None, stop_time: float | None = None, margin_s: float = 0.05
) -> float:
    """Time (s) ``margin_s`` before PhantomContact's largest penetration first turns positive
    in a run of ``spec`` (the branch point of a tissue Monte Carlo): a communication point where
    no sample's tissue has acted yet. Runs the system once, recording Contact.penetration."""
    opts = replace(
        options or MasterOptions(), record=[("Contact", "penetration")], record_interval_s=None, stop_when=None
    )
    with Master(spec, opts) as m:
        r = m.run(stop_time)
    touching = np.flatnonzero(r.data["Contact.penetration"] > 0.0)
    if touching.size == 0:
        raise UserError("first_contact_time: the probe never touches the skin in this run")
    h = r.step_size
    return float(np.floor((r.t[touching[0]] - margin_s - spec.start_time) / h) * h + spec.start_time)


def run_branches(
    spec: SystemSpec,
    t_branch: float,
    samples: list[dict[str, dict[str, Any]]],
    options: MasterOptions | None = None,
    stop_time: float | None = None,
) -> list[RunResult]:
    """Simulate ``spec`` to ``t_branch`` (s) once, save the state, then for each sample
    ({component: {tunable parameter: value}}) restore it, set the sample and run to
    ``stop_time`` (None: the .ssp's). Returns one RunResult per sample, recorded from
    ``t_branch`` on with ``options``' recording."""
    with Master(spec, options) as m:
        if t_branch > spec.start_time:
            m.run(t_branch)
        saved = m.save_state()
        try:
            results = []
            for sample in samples:
                m.restore_state(saved)
                for comp, values in sample.items():
                    m.set_tunable(comp, values)
                results.append(m.run(stop_time))
            return results
        finally:
            m.free_state(saved)
