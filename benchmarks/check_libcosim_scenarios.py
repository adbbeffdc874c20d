"""Every scenario's system.ssp under the Open Simulation Platform's libcosim (its own SSP
importer, run from an unrelated working directory) against our master under Jacobi ordering:
the largest |ΔF| of Contact.F over the common time span (our master stops at the StopRule,
libcosim, reading no annotation of ours, at the DefaultExperiment's stopTime).

Run: python benchmarks/check_libcosim_scenarios.py [--h 0.001] [--json out.json]
(tests/test_cosim_standard_tools.py runs the flat press; this covers every scenario.)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.master import Master, MasterOptions  # noqa: E402
from cosim.run import prepare_scenario  # noqa: E402
from cosim.scenarios import SCENARIOS  # noqa: E402
from cosim.system import read_system  # noqa: E402
from models.build import build_fmus  # noqa: E402


def _libcosim(ssp: Path, n: int, h: float, vrs: list[int]) -> np.ndarray:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(ssp))
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    idx = ex.slave_index_from_instance_name("Contact")
    for vr in vrs:
        obs.start_time_series(idx, vr, CosimVariableType.REAL)
    # False when an FMU ends the run (MotionGenerator's terminateSimulation after the scan's stop
    # delay): the samples up to there are compared
    ex.simulate_until(int(round(n * h * 1e9)))
    return np.array([obs.time_series_real_samples(idx, vr, 0, n + 2)[2] for vr in vrs]).T


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, default=1e-3)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    fmus = build_fmus()
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        elsewhere = Path(tmp) / "elsewhere"
        elsewhere.mkdir()
        for name in SCENARIOS:
            t0 = time.perf_counter()
            prep = prepare_scenario(name, Path(tmp) / name, h=args.h, algorithm="jacobi", fmus=fmus)
            spec = read_system(prep.ssp)
            try:
                opts = MasterOptions(
                    record=[("Contact", "F"), ("Motion", "done")],
                    stop_when=spec.stop_when,
                    stop_delay_s=spec.stop_delay_s,
                )
                with Master(spec, opts) as m:
                    r = m.run()
                ours = r.data["Contact.F"]
                from fmpy import read_model_description

                md = read_model_description(str(spec.components["Contact"].fmu_path))
                vrs = [next(v.valueReference for v in md.modelVariables if v.name == f"F[{i}]") for i in range(1, 7)]
                n = int(round((spec.stop_time - spec.start_time) / args.h))
            finally:
                spec.cleanup()
            here = os.getcwd()
            os.chdir(elsewhere)
            try:
                theirs = _libcosim(prep.ssp, n, args.h, vrs)
            finally:
                os.chdir(here)
            k = min(len(ours), len(theirs))
            out[name] = {
                "compared_steps": k,
                "ours_end_s": float(r.t[-1]),
                "ssp_stop_time_s": spec.stop_time,
                "max_abs_dF_N": float(np.abs(theirs[:k] - ours[:k]).max()),
                "max_abs_F_N": float(np.abs(ours).max()),
                "wall_s": time.perf_counter() - t0,
            }
            print(name, out[name], flush=True)
    worst = max(v["max_abs_dF_N"] for v in out.values())
    print("worst max |dF| over all scenarios:", worst)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0 if worst <= 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
