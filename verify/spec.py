"""The requirements file of ``robust verify``: TOML, read with tomllib, checked before any work.

Form (every key but ``scenario`` and one requirement optional; SI units as the keys say)::

    scenario = "moving-chest"          # robust scan --list
    samples = 200                      # Monte Carlo samples N > 0 (default 100)
    seed = 0                           # seed of the samples and of the optimiser
    duration_s = 22.0                  # run length override (s); default the scenario's
    probability_threshold = 0.05       # a requirement holds if its P(violation) upper 95 % bound <= this
    workers = 2                        # local worker processes

    [set]                              # fixed overrides of every run (any SimParams key)
    "impedance.Kz" = 72.0

    [parameters."contact.tissue_stiffness_N_per_m"]
    distribution = "uniform"           # uniform | normal (mean, std) | lognormal (mu, sigma of ln x)
    low = 400.0                        #   | triangular (mode); all truncated to [low, high]
    high = 1200.0
    nominal = 700.0                    # the nominal run's value (default: scenario/[set] value)

    [requirements.force_band]
    stl = "always[scan] (F_zU >= 3.0 and F_zU <= 10.0)"   # robust verify --list-signals
    [requirements.phase_margin]
    analysis = "phase_margin_deg >= 45"
    description = "..."                # optional text for the report

    [falsification]
    budget = 40                        # co-simulations per requirement (0: off; default 0)
    optimizer = "CMA"                  # a nevergrad optimizer name (see DEFAULT_OPTIMIZER)
    stop_at_violation = true
    requirements = ["force_band"]      # default: every requirement

    [sensitivity]
    sobol_n = 64                       # Sobol base N (power of 2; 0: off, the default);
                                       # costs N (D + 2) co-simulations for D parameters

:func:`load_spec` returns a :class:`Spec` or raises :class:`SpecError` listing every mistake,
one line each, ``FILE:LINE: key: problem``.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from robust_core.errors import UserError
from robust_core.io.toml_lines import TomlLines as _Locator
from robust_core.params import SimParams

from .analysis_req import AnalysisRequirement, parse_analysis
from .distributions import DISTRIBUTIONS, Parameter
from .stl import StlRequirement, parse_stl

__all__ = ["Spec", "Requirement", "SpecError", "load_spec", "spec_from_text"]


class SpecError(UserError):
    """A requirements file with mistakes; ``errors`` holds one line per mistake."""

    def __init__(self, errors: list[str]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(self.errors))


DEFAULT_OPTIMIZER = "CMA"
"""nevergrad's CMA-ES: it found the corner violations of the acceptance tests most often at a 40-run
budget among DE, PSO, OnePlusOne, DiagonalCMA and random search. NGOpt is not the default: with
nevergrad 1.0.12 and numpy 2.4 its meta-model raises in a helper thread and the search hangs, and
the scipy-based optimisers (NelderMead, Powell, Cobyla, SQP) fail to start."""


@dataclass(frozen=True)
class Requirement:
    name: str
    kind: str
    """'stl' or 'analysis'."""
    text: str
    check: StlRequirement | AnalysisRequirement
    description: str = ""

    @property
    def unit(self) -> str:
        return self.check.unit


@dataclass(frozen=True)
class Spec:
    path: str
    sha256: str
    scenario: str
    samples: int
    seed: int
    duration_s: float | None
    probability_threshold: float
    workers: int
    fixed: dict[str, Any]
    parameters: list[Parameter]
    requirements: dict[str, Requirement]
    falsification_budget: int = 0
    optimizer: str = DEFAULT_OPTIMIZER
    stop_at_violation: bool = True
    falsify: tuple[str, ...] = ()
    sobol_n: int = 0
    nominal: dict[str, float] = field(default_factory=dict)
    """The nominal run's values of the uncertain parameters."""


_BROKEN = {"NGOpt", "NelderMead", "Powell", "Cobyla", "SQP", "MetaModel"}

_TOP = {"scenario", "samples", "seed", "duration_s", "probability_threshold", "workers", "set", "parameters",
        "requirements", "falsification", "sensitivity"}
_REQ = {"stl", "analysis", "description"}
_FALS = {"budget", "optimizer", "stop_at_violation", "requirements"}
_SENS = {"sobol_n"}


def load_spec(path: str | Path) -> Spec:
    """Read and check the requirements file at ``path``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError([f"{p}: cannot read the requirements file ({getattr(exc, 'strerror', None) or exc})"]) from None
    return spec_from_text(text, str(p))


def spec_from_text(text: str, name: str = "<spec>") -> Spec:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError([f"{name}: not valid TOML: {exc}"]) from None
    loc = _Locator(text)
    errors: list[str] = []

    def err(path: tuple[str, ...], message: str) -> None:
        line = loc.line(*path)
        where = f"{name}:{line}" if line else name
        key = ".".join(f'"{k}"' if "." in k else k for k in path)
        errors.append(f"{where}: {key}: {message}" if key else f"{where}: {message}")

    for k in doc:
        if k not in _TOP:
            err((k,), f"unknown key; known: {', '.join(sorted(_TOP))}")

    def number(path, value, *, integer=False, default=None, minimum=None, strict=False):
        if value is None:
            return default
        ok = isinstance(value, int) if integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not ok or not math.isfinite(value):
            err(path, f"must be {'an integer' if integer else 'a number'}, got {value!r}")
            return default
        if minimum is not None and (value <= minimum if strict else value < minimum):
            err(path, f"must be {'>' if strict else '>='} {minimum}, got {value!r}")
            return default
        return value

    from cosim.scenarios import SCENARIOS

    scenario = doc.get("scenario")
    if scenario is None:
        err((), "missing key 'scenario' (robust scan --list)")
    elif scenario not in SCENARIOS:
        err(("scenario",), f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    samples = number(("samples",), doc.get("samples"), integer=True, default=100, minimum=1)
    seed = number(("seed",), doc.get("seed"), integer=True, default=0, minimum=0)
    duration = number(("duration_s",), doc.get("duration_s"), minimum=0, strict=True)
    threshold = number(("probability_threshold",), doc.get("probability_threshold"), default=0.05, minimum=0)
    if threshold is not None and threshold > 1:
        err(("probability_threshold",), f"must be <= 1, got {threshold!r}")
    workers = number(("workers",), doc.get("workers"), integer=True, default=2, minimum=1)

    fixed = doc.get("set", {})
    if not isinstance(fixed, dict):
        err(("set",), "must be a table of KEY = VALUE")
        fixed = {}
    base = SimParams()
    for k, v in fixed.items():
        try:
            base.with_values({k: v})
        except UserError as exc:
            err(("set", k), str(exc))
    try:
        scen_values = SCENARIOS[scenario].values if scenario in SCENARIOS else {}
        start = SimParams().with_values({**scen_values, **fixed})
    except UserError:
        start = None
    flat = start.flat() if start is not None else {}

    params: list[Parameter] = []
    nominal: dict[str, float] = {}
    table = _section(doc, "parameters", err, 'must hold tables [parameters."KEY"]')
    for key, path, d in _entries(table, "parameters", err, "must be a table with distribution, low, high"):
        current = _current_value(flat, key)
        try:
            base.with_values({key: 1.0})
        except UserError as exc:
            if "unknown parameter" in str(exc):
                err(path, str(exc))
                continue
        if current is not None and not isinstance(current, (int, float)) or isinstance(current, bool):
            err(path, f"is not a scalar number (its value is {current!r}); only scalar keys can be uncertain")
            continue
        if isinstance(current, int):
            err(path, f"is an integer parameter (value {current!r}); only real-valued keys can be uncertain")
            continue
        dist = d.get("distribution")
        if dist not in DISTRIBUTIONS:
            err(path + ("distribution",), f"must be one of {', '.join(DISTRIBUTIONS)}, got {dist!r}")
            continue
        allowed = {"distribution", "low", "high", "nominal", *DISTRIBUTIONS[dist]}
        bad = [k for k in d if k not in allowed]
        for k in bad:
            err(path + (k,), f"unknown key for a {dist} distribution; allowed: {', '.join(sorted(allowed))}")
        missing = [k for k in ("low", "high", *DISTRIBUTIONS[dist]) if k not in d]
        for k in missing:
            err(path, f"missing key {k!r} (a {dist} distribution needs low, high"
                      + "".join(f", {s}" for s in DISTRIBUTIONS[dist]) + ")")
        vals = {k: number(path + (k,), d[k]) for k in ("low", "high", *DISTRIBUTIONS[dist]) if k in d}
        if bad or missing or any(v is None for v in vals.values()):
            continue
        par = Parameter(key, dist, float(vals["low"]), float(vals["high"]),
                        {k: float(vals[k]) for k in DISTRIBUTIONS[dist]})
        try:
            par.check()
        except UserError as exc:
            err(path, str(exc).split(": ", 1)[-1] if str(exc).startswith("parameter") else str(exc))
            continue
        bad_bound = False
        for end in ("low", "high"):
            try:
                base.with_values({**fixed, key: vals[end]})
            except UserError as exc:
                err(path + (end,), str(exc))
                bad_bound = True
        if bad_bound:
            continue
        nom = d.get("nominal", current)
        nom = number(path + ("nominal",), nom)
        if nom is None:
            continue
        if not par.low <= nom <= par.high:
            err(path + (("nominal",) if "nominal" in d else ()),
                f"nominal value {nom!r} is outside the bounds [{par.low!r}, {par.high!r}]"
                + ("" if "nominal" in d else " (it is the scenario's value; set 'nominal' or widen the bounds)"))
            continue
        params.append(Parameter(key, dist, par.low, par.high, par.shape, float(nom)))
        nominal[key] = float(nom)

    reqs: dict[str, Requirement] = {}
    rtable = _section(doc, "requirements", err,
                      "at least one [requirements.NAME] with stl = \"...\" or analysis = \"...\" is needed",
                      required=True)
    for rname, path, r in _entries(rtable, "requirements", err,
                                   "must be a table with stl = \"...\" or analysis = \"...\""):
        for k in r:
            if k not in _REQ:
                err(path + (k,), f"unknown key; allowed: {', '.join(sorted(_REQ))}")
        kinds = [k for k in ("stl", "analysis") if k in r]
        if len(kinds) != 1:
            err(path, "needs exactly one of stl = \"...\" or analysis = \"...\"")
            continue
        kind = kinds[0]
        try:
            check = parse_stl(r[kind]) if kind == "stl" else parse_analysis(r[kind])
        except UserError as exc:
            err(path + (kind,), str(exc))
            continue
        reqs[rname] = Requirement(rname, kind, r[kind], check, str(r.get("description", "")))

    fals = _table(doc, "falsification", _FALS, err)
    budget = number(("falsification", "budget"), fals.get("budget"), integer=True, default=0, minimum=0)
    optimizer = fals.get("optimizer", DEFAULT_OPTIMIZER)
    import nevergrad as ng

    if not isinstance(optimizer, str) or optimizer not in ng.optimizers.registry:
        err(("falsification", "optimizer"), f"unknown nevergrad optimizer {optimizer!r} (e.g. CMA, DE, PSO, "
                                            "TwoPointsDE, OnePlusOne, RandomSearch)")
    elif optimizer in _BROKEN:
        err(("falsification", "optimizer"), f"{optimizer!r} does not run with the installed nevergrad/numpy/scipy "
                                            "(see verify.spec.DEFAULT_OPTIMIZER); use CMA, DE, PSO or OnePlusOne")
    stop = fals.get("stop_at_violation", True)
    if not isinstance(stop, bool):
        err(("falsification", "stop_at_violation"), f"must be true or false, got {stop!r}")
    which = fals.get("requirements", list(rtable))
    if not isinstance(which, list) or any(w not in rtable for w in which):
        err(("falsification", "requirements"), f"must list requirement names of this file ({', '.join(rtable)}), "
                                               f"got {which!r}")
        which = []
    if budget and not params:
        err(("falsification", "budget"), "falsification needs at least one [parameters.\"KEY\"] to search over")

    sens = _table(doc, "sensitivity", _SENS, err)
    sobol_n = number(("sensitivity", "sobol_n"), sens.get("sobol_n"), integer=True, default=0, minimum=0)
    if sobol_n and (sobol_n & (sobol_n - 1)):
        err(("sensitivity", "sobol_n"), f"must be a power of 2 (Sobol' sequence balance), got {sobol_n}")
    if sobol_n and not params:
        err(("sensitivity", "sobol_n"), "Sobol indices need at least one [parameters.\"KEY\"]")

    if errors:
        raise SpecError(errors)
    return Spec(path=name, sha256=hashlib.sha256(text.encode()).hexdigest(), scenario=scenario, samples=samples,
                seed=seed, duration_s=None if duration is None else float(duration),
                probability_threshold=float(threshold), workers=workers, fixed=dict(fixed), parameters=params,
                requirements=reqs, falsification_budget=budget, optimizer=optimizer, stop_at_violation=stop,
                falsify=tuple(which), sobol_n=sobol_n, nominal=nominal)


def _section(doc: dict, name: str, err, message: str, required: bool = False) -> dict:
    """The table [name."KEY"] of tables, {} after err(message) when it is none (or, if
    ``required``, empty)."""
    t = doc.get(name, {})
    if not isinstance(t, dict) or (required and not t):
        err((name,), message)
        return {}
    return t


def _entries(section: dict, name: str, err, message: str):
    """(key, its path, its table) of each entry of ``section``, lazily (the errors keep the file's
    order); err(message) for an entry that is no table."""
    for key, d in section.items():
        path = (name, key)
        if not isinstance(d, dict):
            err(path, message)
            continue
        yield key, path, d


def _table(doc: dict, name: str, allowed: set[str], err) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        err((name,), "must be a table")
        return {}
    for k in t:
        if k not in allowed:
            err((name, k), f"unknown key; allowed: {', '.join(sorted(allowed))}")
    return t


def _current_value(flat: dict[str, Any], key: str) -> Any:
    """The scenario's (and [set]'s) value of ``key``; the Kc aliases read their entry of Kc."""
    from robust_core.params import KC_AXES

    group, _, name = key.partition(".")
    if group == "impedance" and name in KC_AXES and "impedance.Kc" in flat:
        return float(flat["impedance.Kc"][KC_AXES.index(name)])
    return flat.get(key)
