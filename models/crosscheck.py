"""A cross-check folder in the manner of the FMI Cross-Check rules (modelica/fmi-cross-check):
per FMU and FMI version, ``<Model>.fmu``, the reference input ``<Model>_in.csv``, the reference
result ``<Model>_ref.csv``, the options ``<Model>_ref.opt`` (StartTime, StopTime, StepSize,
RelTol) and a ``README.md``, under ``<out>/fmus/<fmi version>/cs/<platform>/RobUSt-sim/<version>/<Model>/``
(rules 4.1, 9.1.4-9.1.5 and the repository's README: ``out`` is a vendor repository's root,
which ``python -m fmpy.cross_check.validate_vendor_repo out`` validates; every CSV at most
1 MB, rule 10). Two things the rules cannot hold: the tool ID ``RobUSt-sim`` is not in
fmi-standard.org's tools.csv (a tool is added there by its vendor), and FMI 3.0 has no place in
them yet (FMI versions 1.0 and 2.0 only): its folders follow the same layout with FMI 3.0's
platform name ``x86_64-linux``, as Reference-FMUs name it.

The references are simulated by fmpy's ``simulate_fmu`` (inputs applied at each communication
point, outputs read after each step) from the FMU's defaults plus the input file; nothing else
is set, so another tool reproduces them from these files alone. Each input is chosen so that an
independent computation predicts the result (tests/test_crosscheck.py):

- PhantomContact: the face, level and straight down, descends into the built-in flat skin
  z = 0 at constant speed: F_normal = F[3] = k d + c d' while d = -p[3] > 0 (Kelvin-Voigt,
  each sample carrying 1/M of k and c), 0 before;
- PandaImpedance: the reference held at the start pose and a 5 N push along +z_B from 0.2 s:
  the probe settles at R_B_U K^-1 R_B_U^T F from its start (eq. 6's spring, K = diag(Kc[1..3]));
- MotionGenerator: no path, the actual pose held: the reference stays at FK(q0) (Pinocchio).

Run: ``robust crosscheck --out DIR`` (regenerates every file; FMUs built if missing or stale).
"""

from __future__ import annotations

import importlib.metadata
import shutil
from pathlib import Path

import numpy as np

from models.variables import P_READY, QUAT_READY

__all__ = ["CASES", "write_crosscheck", "case_dir"]

STEP_S = 1e-3
VERSION = importlib.metadata.version("robust-sim")
"""robust-sim's version as installed (pyproject.toml is its one place; an installed package has no
pyproject.toml beside it, and tomllib is not in Python 3.10)."""
CASES = {
    # model: (stop time s, outputs recorded)
    "PhantomContact": (0.5, ["F[1]", "F[2]", "F[3]", "F[4]", "F[5]", "F[6]", "F_normal", "penetration"]),
    "PandaImpedance": (6.0, ["p[1]", "p[2]", "p[3]", "quat[1]", "quat[2]", "quat[3]", "quat[4]"]),
    "MotionGenerator": (0.2, ["p_ref[1]", "p_ref[2]", "p_ref[3]", "q_ref[1]", "q_ref[2]", "q_ref[3]", "q_ref[4]"]),
}
PLATFORM = {2: "linux64", 3: "x86_64-linux"}
TOOL_ID = "RobUSt-sim"
MAX_CSV_BYTES = 1_000_000
"""Rule 10 of the FMI Cross-Check rules: "A CSV file must not be larger than 1 Megabyte"."""


def case_dir(out: str | Path, fmi_version: int, model: str) -> Path:
    return Path(out) / "fmus" / f"{fmi_version}.0" / "cs" / PLATFORM[fmi_version] / TOOL_ID / VERSION / model


def _inputs(model: str, stop: float, fmu: Path) -> np.ndarray:
    """Every input of the FMU (the cross-check rules want them all), at its start value unless
    the case drives it."""
    from fmpy import read_model_description

    t = np.round(np.arange(0.0, stop + STEP_S / 2, STEP_S), 12)
    md = read_model_description(str(fmu))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "input"}
    cols: dict[str, np.ndarray] = {}
    if model == "PhantomContact":
        speed = 0.012  # m/s down: from a 3 mm gap to 3 mm deep in 0.5 s
        cols = {"p[1]": 0 * t, "p[2]": 0 * t, "p[3]": 0.003 - speed * t, "v[3]": 0 * t - speed}
    elif model == "PandaImpedance":
        cols = {f"p_ref[{i + 1}]": 0 * t + P_READY[i] for i in range(3)}
        cols.update({f"q_ref[{i + 1}]": 0 * t + QUAT_READY[i] for i in range(4)})
        cols["F_ext[3]"] = np.where(t >= 0.2, 5.0, 0.0)
    else:
        cols = {f"p[{i + 1}]": 0 * t + P_READY[i] for i in range(3)}
        cols.update({f"quat[{i + 1}]": 0 * t + QUAT_READY[i] for i in range(4)})
    unknown = set(cols) - set(start)
    if unknown:
        raise ValueError(f"cross-check case {model}: {sorted(unknown)} are not inputs of {fmu}")
    arr = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in start])
    arr["time"] = t
    for n, x in start.items():
        arr[n] = cols.get(n, x)
    return arr


README = """# {model} (FMI {v}.0 Co-Simulation), RobUSt-sim {version}

Reference result of `{model}.fmu` simulated by fmpy `simulate_fmu` from the FMU's default
parameters and start values with the inputs of `{model}_in.csv` (set at each communication
point, held over the step), fixed step {step} s, outputs read after each step.
Options: `{model}_ref.opt`. Regenerate: `robust crosscheck --out DIR`.

What an independent computation predicts: {check}
"""
CHECKS = {
    "PhantomContact": "F_normal = F[3] = k d + c d' for d = -p[3] > 0 (flat skin z = 0, level face), else 0.",
    "PandaImpedance": "the probe settles R_B_U K^-1 R_B_U^T (0, 0, 5 N) away from its start pose.",
    "MotionGenerator": "p_ref, q_ref stay at FK(q0) of the Panda with the probe (Pinocchio).",
}


def write_crosscheck(out: str | Path, fmus: dict[int, dict[str, Path]]) -> list[Path]:
    """Write the cross-check folders of ``fmus`` ({FMI version: {model: .fmu}}) under ``out``;
    returns the case folders. Every file is rewritten (a folder is replaced whole)."""
    from fmpy import simulate_fmu
    from fmpy.util import write_csv

    written = []
    for v, models in sorted(fmus.items()):
        for model, fmu in models.items():
            stop, outputs = CASES[model]
            d = case_dir(out, v, model)
            if d.exists():
                shutil.rmtree(d)
            d.mkdir(parents=True)
            shutil.copyfile(fmu, d / f"{model}.fmu")
            inputs = _inputs(model, stop, Path(fmu))
            write_csv(str(d / f"{model}_in.csv"), inputs)
            res = simulate_fmu(
                str(fmu),
                start_time=0.0,
                stop_time=stop,
                step_size=STEP_S,
                output_interval=STEP_S,
                input=inputs,
                output=outputs,
            )
            write_csv(str(d / f"{model}_ref.csv"), res)
            (d / f"{model}_ref.opt").write_text(
                f"StartTime, 0.0\nStopTime, {stop!r}\nStepSize, {STEP_S!r}\nRelTol, 1e-06\n"
            )
            for csv in (d / f"{model}_in.csv", d / f"{model}_ref.csv"):
                if csv.stat().st_size > MAX_CSV_BYTES:  # the case's stop time or outputs must shrink
                    raise ValueError(
                        f"cross-check case {model}: {csv} is {csv.stat().st_size} bytes, "
                        f"more than the rules' {MAX_CSV_BYTES}"
                    )
            (d / "README.md").write_text(
                README.format(model=model, v=v, version=VERSION, step=STEP_S, check=CHECKS[model])
            )
            written.append(d)
    return written
