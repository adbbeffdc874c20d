"""The requirements file of ``robust verify``: TOML, read with tomllib, checked before any work.

Form (every key but ``scenario`` and one requirement optional; SI units as the keys say)::

    scenario = "moving-chest"          # a built-in (robust scenarios list) or a scenario file,
                                       #   relative to this file's folder
    samples = 200                      # Monte Carlo samples N > 0 (default 100), or "auto" (sequential)
    max_samples = 2000                 # with samples = "auto": the most it may draw (default 1000)
    seed = 0                           # seed of the samples and of the optimiser
    duration_s = 22.0                  # run length override (s); default the scenario's
    probability_threshold = 0.05       # default of every requirement's threshold p, in (0, 1)
    confidence = 0.95                  # default of every requirement's one-sided bounds, in (0, 1)
    sample_failures = "violation"      # a sample whose set-up or simulation fails: "violation" | "exclude"
    workers = 2                        # local worker processes

    [set]                              # fixed overrides of every run (any SimParams key)
    "impedance.Kz" = 72.0

    [parameters."contact.tissue_stiffness_N_per_m"]
    distribution = "uniform"           # uniform | normal (mean, std) | lognormal (mu, sigma of ln x)
    low = 400.0                        #   | triangular (mode); all truncated to [low, high]
    high = 1200.0
    nominal = 700.0                    # the nominal run's value (default: scenario/[set] value)
    source = "analysis/design.py DesignSpec"   # a citation, a measurement, or "assumption: reason"

    [parameters."contact.friction_coefficient"]
    nature = "epistemic"               # a fixed value nobody knows: an interval, no distribution;
    low = 0.02                         #   Monte Carlo runs at each corner of the epistemic box
    high = 0.30                        #   and the verdict is the worst (the upper probability)

    [requirements.force_band]
    stl = "always[scan] (F_zU >= 3.0 and F_zU <= 10.0)"   # robust verify --list-signals
    quantifier = "probabilistic"       # P(violation) <= p (default) | "worst-case": for every
                                       #   admissible parameter (any counterexample violates it)
    probability_threshold = 0.01       # this requirement's p (default: the spec's)
    confidence = 0.95                  # of its one-sided bounds (default: the spec's)
    [requirements.phase_margin]
    analysis = "phase_margin_deg >= 45"
    description = "..."                # optional text for the report

    [falsification]
    budget = 40                        # co-simulations per requirement and restart (0: off; default 0)
    optimizer = "CMA"                  # CMA (CMA-ES), DE, TwoPointsDE, PSO, OnePlusOne, RandomSearch
    restarts = 1                       # independent searches, each its own seed and budget
    max_wall_s = 600.0                 # stop a search after this wall time (default: none)
    seed_from_montecarlo = 3           # start from the worst Monte Carlo samples too (default 3)
    stop_at_violation = true
    requirements = ["force_band"]      # default: every requirement

    [rare_event]                       # P(violation) far below 1/samples: subset simulation
    requirements = ["no_reflex"]       #   (OpenTURNS SubsetSampling, Au & Beck 2001)
    samples_per_level = 1000           #   default 1000; conditional_probability 0.1 by default
    max_levels = 8

    [synthesis]                        # for which values of a design parameter does it hold?
    parameter = "impedance.Kz"
    low = 100.0
    high = 400.0
    requirement = "force_band"
    points = 5                         # the first grid (default 5), then bisection of each
    refine = 3                         #   holds/not-holds boundary (default 3 halvings)
    samples = 100                      # Monte Carlo samples per value (default: the spec's)

    [motion_search]                    # falsification over the body's motion (verify.motion):
    requirements = ["force_band"]      #   a piecewise-linear profile through control_points knots,
    control_points = 13                #   |dz| <= max_abs_m, |d dz/dt| <= max_rate_m_per_s
    max_abs_m = 0.010
    max_rate_m_per_s = 0.031
    budget = 20

    [sensitivity]
    sobol_n = 64                       # Sobol base N (power of 2; 0: off, the default);
                                       # costs N (D + 2) co-simulations for D parameters

A validation spec names an experiment set instead of a scenario (verify.agreement; ``robust
validate`` runs verify/specs/paper_validation.toml)::

    experiments = "paper"              # the paper's ten scans and its accuracy experiment per sample
    samples = 200                      # Monte Carlo samples per branch
    corner_design = "screened"         # "screened": each epistemic input one at a time, then the vertices
                                       #   its effects point to; "sobol": a balanced two-level design
    corners = 10                       # the most co-simulated vertices ("screened") or the Sobol corners
    corner_samples = 12                # samples per corner (default samples // 10, at least 2)
    screen_samples = 3                 # samples at each end of each input ("screened"; default 4)
    accuracy = true                    # run the accuracy experiment (Fig. 7) in every sample
    [branches]                         # fix a branch input (default: every plausible value)
    "robot.friction_link_side" = true
    [requirements.moving_std]
    agreement = "moving_std"           # the paper's number inside the model's 5-95 % p-box

Its uncertain inputs are robust_core.uncertainty's table (``robust validate --list-uncertain``),
so it holds no [parameters], [set], falsification, rare events, synthesis or sensitivity.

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

from .agreement import AGREEMENT_CONFIDENCE, EXPERIMENT_SETS, AgreementRequirement, parse_agreement
from .analysis_req import AnalysisRequirement, parse_analysis
from .decide import QUANTIFIERS
from .distributions import DISTRIBUTIONS, NATURES, Parameter
from .stl import StlRequirement, parse_stl

__all__ = ["Spec", "Requirement", "SpecError", "load_spec", "spec_from_text"]


class SpecError(UserError):
    """A requirements file with mistakes; ``errors`` holds one line per mistake."""

    def __init__(self, errors: list[str]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(self.errors))


OPTIMIZERS = {
    "CMA": "CMA-ES (Hansen)",
    "DE": "differential evolution",
    "TwoPointsDE": "DE, two-point crossover",
    "PSO": "particle swarm",
    "OnePlusOne": "(1+1) evolution strategy",
    "RandomSearch": "uniform random search (the baseline)",
}
"""The nevergrad optimisers a spec may name: the ones that run with the installed nevergrad/numpy
(NGOpt hangs, the scipy-based ones fail to start; see DEFAULT_OPTIMIZER)."""

SAMPLE_FAILURES = ("violation", "exclude")
"""How a sample whose set-up or simulation failed counts: as a violation (the default: it did not
show the requirement holds) or excluded from n (reported as failed beside the verdict)."""

DEFAULT_OPTIMIZER = "CMA"
"""nevergrad's CMA-ES: it found the corner violations of the acceptance tests most often at a 40-run
budget among DE, PSO, OnePlusOne, DiagonalCMA and random search. NGOpt is not the default: with
nevergrad 1.0.12 and numpy 2.4 its meta-model raises in a helper thread and the search hangs, and
the scipy-based optimisers (NelderMead, Powell, Cobyla, SQP) fail to start."""


@dataclass(frozen=True)
class Requirement:
    name: str
    kind: str
    """'stl', 'analysis' or 'agreement' (a validation spec's)."""
    text: str
    check: StlRequirement | AnalysisRequirement | AgreementRequirement
    description: str = ""
    quantifier: str = "probabilistic"
    """'probabilistic' (P(violation) <= probability_threshold) or 'worst-case'."""
    probability_threshold: float = 0.05
    confidence: float = 0.95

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
    confidence: float = 0.95
    sequential: bool = False
    """samples = "auto": draw in looks until every requirement is decided or max_samples is reached."""
    max_samples: int = 1000
    sample_failures: str = "violation"
    restarts: int = 1
    max_wall_s: float | None = None
    seed_from_montecarlo: int = 3
    rare_event: dict[str, Any] = field(default_factory=dict)
    """requirements, samples_per_level, conditional_probability, max_levels (empty: off)."""
    synthesis: dict[str, Any] = field(default_factory=dict)
    """parameter, low, high, requirement, points, refine, samples (empty: off)."""
    motion_search: dict[str, Any] = field(default_factory=dict)
    """requirements, control_points, max_abs_m, max_rate_m_per_s, budget, optimizer (empty: off)."""
    experiments: str | None = None
    """A validation spec's experiment set (verify.agreement.EXPERIMENT_SETS); None: a scenario spec."""
    corners: int = 4
    corner_samples: int | None = None
    corner_design: str = "sobol"
    """How a validation spec chooses its epistemic corners (cosim.validation.CORNER_DESIGNS)."""
    screen_samples: int = 4
    accuracy: bool = True
    branches: dict[str, Any] = field(default_factory=dict)
    uncertain: tuple = ()
    """The uncertainty table of a validation spec (empty: robust_core.uncertainty.UNCERTAIN)."""

    @property
    def aleatory(self) -> list[Parameter]:
        return [p for p in self.parameters if not p.epistemic]

    @property
    def epistemic(self) -> list[Parameter]:
        return [p for p in self.parameters if p.epistemic]


_BROKEN = {"NGOpt", "NelderMead", "Powell", "Cobyla", "SQP", "MetaModel"}

_TOP = {
    "scenario",
    "samples",
    "max_samples",
    "seed",
    "duration_s",
    "probability_threshold",
    "confidence",
    "sample_failures",
    "workers",
    "set",
    "parameters",
    "requirements",
    "falsification",
    "sensitivity",
    "rare_event",
    "synthesis",
    "motion_search",
    "experiments",
    "corners",
    "corner_samples",
    "corner_design",
    "screen_samples",
    "accuracy",
    "branches",
}
_REQ = {"stl", "analysis", "agreement", "description", "quantifier", "probability_threshold", "confidence"}
_EXPERIMENT_ONLY = ("corners", "corner_samples", "corner_design", "screen_samples", "accuracy", "branches")
"""Top-level keys only a validation spec (``experiments = ...``) reads."""
_SCENARIO_ONLY = ("scenario", "set", "parameters", "falsification", "sensitivity", "rare_event", "synthesis")
_SCENARIO_ONLY += ("motion_search", "max_samples")
"""Top-level keys a validation spec refuses: its inputs are the uncertainty table's, its samples fixed."""
_FALS = {"budget", "optimizer", "stop_at_violation", "requirements", "restarts", "max_wall_s", "seed_from_montecarlo"}
_SENS = {"sobol_n"}
_RARE = {"requirements", "samples_per_level", "conditional_probability", "max_levels"}
_SYNTH = {"parameter", "low", "high", "requirement", "points", "refine", "samples"}
_MOTION = {"requirements", "control_points", "max_abs_m", "max_rate_m_per_s", "budget", "optimizer"}
MAX_EPISTEMIC_CORNERS = 16
"""At most 2^4 corners of the epistemic box are run (each a whole Monte Carlo)."""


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
    c = _Checker(doc, _Locator(text), name)
    for k in doc:
        if k not in _TOP:
            c.err((k,), f"unknown key; known: {', '.join(sorted(_TOP))}")
    if "experiments" in doc:
        return _validation_spec(c, text, name)
    for k in _EXPERIMENT_ONLY:
        if k in doc:
            c.err((k,), 'is only read by a validation spec (experiments = "paper")')
    top = _top_level(c)
    fixed, base, flat = _fixed(c, top["scenario_obj"])
    params, nominal = _parameters(c, fixed, base, flat)
    reqs = _requirements(c, top, flat)
    names = list(doc.get("requirements", {}) if isinstance(doc.get("requirements"), dict) else {})
    fals = _falsification(c, names, params)
    sobol_n = _sobol_n(c, doc, params)
    rare = _rare_event(c, names, params)
    synth = _synthesis(c, names, base, fixed, top)
    motion = _motion_search(c, names, top)
    _check_corners(c, params)
    if c.errors:
        raise SpecError(c.errors)
    return Spec(
        path=name,
        sha256=hashlib.sha256(text.encode()).hexdigest(),
        scenario=top["scenario"],
        samples=top["samples"],
        seed=top["seed"],
        duration_s=top["duration_s"],
        probability_threshold=top["threshold"],
        workers=top["workers"],
        fixed=dict(fixed),
        parameters=params,
        requirements=reqs,
        falsification_budget=fals["budget"],
        optimizer=fals["optimizer"],
        stop_at_violation=fals["stop"],
        falsify=tuple(fals["which"]),
        sobol_n=sobol_n,
        nominal=nominal,
        confidence=top["confidence"],
        sequential=top["sequential"],
        max_samples=top["max_samples"],
        sample_failures=top["failures"],
        restarts=fals["restarts"],
        max_wall_s=fals["max_wall_s"],
        seed_from_montecarlo=fals["seed_mc"],
        rare_event=rare,
        synthesis=synth,
        motion_search=motion,
    )


def _sobol_n(c: _Checker, doc: dict, params: list[Parameter]) -> int:
    """[sensitivity] sobol_n: 0 (none) or a power of 2, with at least one parameter."""
    sens = _table(doc, "sensitivity", _SENS, c.err)
    sobol_n = c.number(("sensitivity", "sobol_n"), sens.get("sobol_n"), integer=True, default=0, minimum=0)
    if sobol_n and (sobol_n & (sobol_n - 1)):
        c.err(("sensitivity", "sobol_n"), f"must be a power of 2 (Sobol' sequence balance), got {sobol_n}")
    if sobol_n and not params:
        c.err(("sensitivity", "sobol_n"), 'Sobol indices need at least one [parameters."KEY"]')
    return sobol_n


def _check_corners(c: _Checker, params: list[Parameter]) -> None:
    """At most MAX_EPISTEMIC_CORNERS corners of the epistemic parameters' box."""
    n_epi = sum(p.epistemic for p in params)
    if 2**n_epi > MAX_EPISTEMIC_CORNERS:
        c.err(
            ("parameters",),
            f"{n_epi} epistemic parameters make {2**n_epi} corners, above the limit of "
            f"{MAX_EPISTEMIC_CORNERS} (each corner is a whole Monte Carlo): keep the ones that "
            "matter by the Sobol indices and fix the rest",
        )


class _Checker:
    """Collects the spec's mistakes, each ``FILE:LINE: key: problem``."""

    def __init__(self, doc: dict, loc: _Locator, name: str) -> None:
        self.doc, self.loc, self.name = doc, loc, name
        self.errors: list[str] = []

    def err(self, path: tuple[str, ...], message: str) -> None:
        line = self.loc.line(*path)
        where = f"{self.name}:{line}" if line else self.name
        key = ".".join(f'"{k}"' if "." in k else k for k in path)
        self.errors.append(f"{where}: {key}: {message}" if key else f"{where}: {message}")

    def number(self, path, value, *, integer=False, default=None, minimum=None, strict=False):
        if value is None:
            return default
        ok = isinstance(value, int) if integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not ok or not math.isfinite(value):
            self.err(path, f"must be {'an integer' if integer else 'a number'}, got {value!r}")
            return default
        if minimum is not None and (value <= minimum if strict else value < minimum):
            self.err(path, f"must be {'>' if strict else '>='} {minimum}, got {value!r}")
            return default
        return value

    def fraction(self, path, value, default):
        """A number strictly inside (0, 1): a probability threshold or a confidence."""
        v = self.number(path, value, default=None)
        if v is None:
            return default if value is None else None
        if not 0.0 < v < 1.0:
            self.err(path, f"must lie strictly between 0 and 1, got {v!r}")
            return None
        return float(v)

    def choice(self, path, value, allowed, default):
        if value is None:
            return default
        if value not in allowed:
            self.err(path, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")
            return default
        return value


def _top_level(c: _Checker) -> dict[str, Any]:
    doc = c.doc
    scenario, sc = doc.get("scenario"), None
    if scenario is None:
        c.err((), "missing key 'scenario' (robust scenarios list, or a scenario file)")
    else:
        sc = _scenario(c, scenario)
        scenario = sc.source if sc is not None else None
    sequential = doc.get("samples") == "auto"
    samples = 0 if sequential else c.number(("samples",), doc.get("samples"), integer=True, default=100, minimum=1)
    max_samples = c.number(("max_samples",), doc.get("max_samples"), integer=True, default=1000, minimum=1)
    if "max_samples" in doc and not sequential:
        c.err(("max_samples",), 'is only read with samples = "auto" (sequential sampling)')
    duration = c.number(("duration_s",), doc.get("duration_s"), minimum=0, strict=True)
    run_length = duration if duration is not None else (sc.duration_s if sc is not None else None)
    return {
        "scenario": scenario,
        "scenario_obj": sc,
        "sequential": sequential,
        "samples": samples,
        "max_samples": max_samples,
        "seed": c.number(("seed",), doc.get("seed"), integer=True, default=0, minimum=0),
        "duration_s": None if duration is None else float(duration),
        "run_length_s": run_length,
        "threshold": c.fraction(("probability_threshold",), doc.get("probability_threshold"), 0.05),
        "confidence": c.fraction(("confidence",), doc.get("confidence"), 0.95),
        "failures": c.choice(("sample_failures",), doc.get("sample_failures"), SAMPLE_FAILURES, "violation"),
        "workers": c.number(("workers",), doc.get("workers"), integer=True, default=2, minimum=1),
    }


def _scenario(c: _Checker, scenario):
    """The spec's scenario: a built-in name, or a scenario file (a relative path is the spec file's
    folder's); None after naming the problem."""
    from cosim.scenarios import SCENARIOS, resolve_scenario

    if not isinstance(scenario, str):
        c.err(("scenario",), f"must be a built-in name or a scenario file's path, got {scenario!r}")
        return None
    here = Path(c.name).parent if c.name and not c.name.startswith("<") else Path(".")
    target = scenario if scenario in SCENARIOS or Path(scenario).is_absolute() else str(here / scenario)
    try:
        return resolve_scenario(target)
    except UserError as exc:
        c.err(("scenario",), f"{exc} (built-ins: robust scenarios list)")
        return None


def _fixed(c: _Checker, sc):
    """[set] checked against SimParams; the defaults and the scenario's flat values."""
    fixed = c.doc.get("set", {})
    if not isinstance(fixed, dict):
        c.err(("set",), "must be a table of KEY = VALUE")
        fixed = {}
    base = SimParams()
    for k, v in fixed.items():
        try:
            base.with_values({k: v})
        except UserError as exc:
            c.err(("set", k), str(exc))
    try:
        start = SimParams().with_values({**(sc.values if sc is not None else {}), **fixed})
    except UserError:
        start = None
    return fixed, base, (start.flat() if start is not None else {})


def _parameters(c: _Checker, fixed, base, flat) -> tuple[list[Parameter], dict[str, float]]:
    params: list[Parameter] = []
    nominal: dict[str, float] = {}
    table = _section(c.doc, "parameters", c.err, 'must hold tables [parameters."KEY"]')
    for key, path, d in _entries(table, "parameters", c.err, "must be a table with distribution, low, high"):
        par = _parameter(c, key, path, d, fixed, base, flat)
        if par is not None:
            params.append(par)
            nominal[key] = par.nominal
    return params, nominal


def _parameter(c: _Checker, key, path, d, fixed, base, flat) -> Parameter | None:
    ok, current = _uncertain_key(c, key, path, base, flat)
    if not ok:
        return None
    nature = c.choice(path + ("nature",), d.get("nature"), NATURES, "aleatory")
    form = _form(c, path, d, nature)
    if form is None:
        return None
    dist, shape_keys = form
    missing = [k for k in ("low", "high", *shape_keys) if k not in d]
    for k in missing:
        c.err(
            path,
            f"missing key {k!r} (a{'n' if dist == 'interval' else ''} {dist} needs low, high"
            + "".join(f", {s}" for s in shape_keys)
            + ")",
        )
    vals = {k: c.number(path + (k,), d[k]) for k in ("low", "high", *shape_keys) if k in d}
    if missing or any(v is None for v in vals.values()):
        return None
    par = Parameter(
        key, dist, float(vals["low"]), float(vals["high"]), {k: float(vals[k]) for k in shape_keys}, nature=nature
    )
    try:
        par.check()
    except UserError as exc:
        c.err(path, str(exc).split(": ", 1)[-1] if str(exc).startswith("parameter") else str(exc))
        return None
    bad_bound = False
    for end in ("low", "high"):
        try:
            base.with_values({**fixed, key: vals[end]})
        except UserError as exc:
            c.err(path + (end,), str(exc))
            bad_bound = True
    if bad_bound:
        return None
    nom = c.number(path + ("nominal",), d.get("nominal", current))
    if nom is None:
        return None
    if not par.low <= nom <= par.high:
        c.err(
            path + (("nominal",) if "nominal" in d else ()),
            f"nominal value {nom!r} is outside the bounds [{par.low!r}, {par.high!r}]"
            + ("" if "nominal" in d else " (it is the scenario's value; set 'nominal' or widen the bounds)"),
        )
        return None
    source = d.get("source", "")
    if not isinstance(source, str):
        c.err(
            path + ("source",), f"must be a text (a citation, a measurement, or 'assumption: reason'), got {source!r}"
        )
        return None
    return Parameter(key, dist, par.low, par.high, par.shape, float(nom), nature, source.strip())


def _uncertain_key(c: _Checker, key, path, base, flat) -> tuple[bool, Any]:
    """Whether ``key`` may be uncertain (a known, real-valued scalar; else named as a mistake),
    and its value in the scenario."""
    current = _current_value(flat, key)
    try:
        base.with_values({key: 1.0})
    except UserError as exc:
        if "unknown parameter" in str(exc):
            c.err(path, str(exc))
            return False, current
    if current is not None and not isinstance(current, (int, float)) or isinstance(current, bool):
        c.err(path, f"is not a scalar number (its value is {current!r}); only scalar keys can be uncertain")
        return False, current
    if isinstance(current, int):
        c.err(path, f"is an integer parameter (value {current!r}); only real-valued keys can be uncertain")
        return False, current
    return True, current


def _form(c: _Checker, path, d: dict, nature: str) -> tuple[str, tuple[str, ...]] | None:
    """(distribution, its shape keys) of a parameter's table, or None after naming what is wrong:
    an epistemic one is an interval ('interval', no shape), an aleatory one a distribution."""
    if nature == "epistemic":
        for k in d:
            if k not in ("nature", "low", "high", "nominal", "source"):
                c.err(
                    path + (k,),
                    "an epistemic parameter is an interval: low, high (and nominal) only, "
                    "no distribution (a fixed value nobody knows is never drawn at random)",
                )
                return None
        return "interval", ()
    dist = d.get("distribution")
    if dist not in DISTRIBUTIONS:
        c.err(path + ("distribution",), f"must be one of {', '.join(DISTRIBUTIONS)}, got {dist!r}")
        return None
    allowed = {"distribution", "low", "high", "nominal", "nature", "source", *DISTRIBUTIONS[dist]}
    bad = [k for k in d if k not in allowed]
    for k in bad:
        c.err(path + (k,), f"unknown key for a {dist} distribution; allowed: {', '.join(sorted(allowed))}")
    return None if bad else (dist, DISTRIBUTIONS[dist])


def _requirements(c: _Checker, top: dict[str, Any], flat) -> dict[str, Requirement]:
    reqs: dict[str, Requirement] = {}
    rtable = _section(
        c.doc,
        "requirements",
        c.err,
        'at least one [requirements.NAME] with stl = "..." or analysis = "..." is needed',
        required=True,
    )
    for rname, path, r in _entries(
        rtable, "requirements", c.err, 'must be a table with stl = "..." or analysis = "..."'
    ):
        for k in r:
            if k not in _REQ:
                c.err(path + (k,), f"unknown key; allowed: {', '.join(sorted(_REQ))}")
        kinds = [k for k in ("stl", "analysis", "agreement") if k in r]
        allowed = ("agreement",) if top.get("experiments") else ("stl", "analysis")
        if len(kinds) != 1 or kinds[0] not in allowed:
            c.err(path, "needs exactly one of " + " or ".join(f'{k} = "..."' for k in allowed))
            continue
        kind = kinds[0]
        quantifier = c.choice(path + ("quantifier",), r.get("quantifier"), QUANTIFIERS, "probabilistic")
        threshold = c.fraction(path + ("probability_threshold",), r.get("probability_threshold"), top["threshold"])
        confidence = c.fraction(path + ("confidence",), r.get("confidence"), top["confidence"])
        try:
            check = _PARSERS[kind](r[kind], top)
        except (UserError, ValueError) as exc:
            c.err(path + (kind,), str(exc))
            continue
        if threshold is None or confidence is None:
            continue
        reqs[rname] = Requirement(
            rname, kind, r[kind], check, str(r.get("description", "")), quantifier, threshold, confidence
        )
    return reqs


_PARSERS = {
    "stl": lambda text, top: parse_stl(text, top["run_length_s"]),
    "analysis": lambda text, top: parse_analysis(text),
    "agreement": lambda text, top: parse_agreement(text),
}
"""Requirement kind -> its parser (text, the top-level values) -> the checked requirement."""


def _validation_spec(c: _Checker, text: str, name: str) -> Spec:
    """A spec with ``experiments = ...`` (module docstring): an experiment set, agreement
    requirements, the uncertainty table's inputs."""
    doc = c.doc
    for k in _SCENARIO_ONLY:
        if k in doc:
            c.err((k,), "a validation spec (experiments = ...) takes its inputs from the uncertainty table "
                  "(robust validate --list-uncertain): remove this key")  # fmt: skip
    from cosim.validation import CORNER_DESIGNS

    exp = c.choice(("experiments",), doc.get("experiments"), EXPERIMENT_SETS, None)
    top = {
        "experiments": exp,
        "samples": c.number(("samples",), doc.get("samples"), integer=True, default=200, minimum=1),
        "seed": c.number(("seed",), doc.get("seed"), integer=True, default=0, minimum=0),
        "duration_s": c.number(("duration_s",), doc.get("duration_s"), minimum=0, strict=True),
        "workers": c.number(("workers",), doc.get("workers"), integer=True, default=2, minimum=1),
        "corners": c.number(("corners",), doc.get("corners"), integer=True, default=4, minimum=0),
        "corner_samples": c.number(("corner_samples",), doc.get("corner_samples"), integer=True, minimum=1),
        "corner_design": c.choice(("corner_design",), doc.get("corner_design"), CORNER_DESIGNS, "sobol"),
        "screen_samples": c.number(("screen_samples",), doc.get("screen_samples"), integer=True, default=4, minimum=1),
        "threshold": 0.05,
        "confidence": AGREEMENT_CONFIDENCE,
        "run_length_s": None,
    }
    accuracy = doc.get("accuracy", True)
    if not isinstance(accuracy, bool):
        c.err(("accuracy",), f"must be true or false, got {accuracy!r}")
    branches = _branches(c, doc.get("branches", {}))
    reqs = _requirements(c, top, {})
    if c.errors:
        raise SpecError(c.errors)
    return Spec(
        path=name, sha256=hashlib.sha256(text.encode()).hexdigest(), scenario=f"experiments:{exp}",
        samples=top["samples"], seed=top["seed"],
        duration_s=None if top["duration_s"] is None else float(top["duration_s"]), probability_threshold=0.05,
        workers=top["workers"], fixed={}, parameters=[], requirements=reqs, confidence=AGREEMENT_CONFIDENCE,
        experiments=exp, corners=top["corners"], corner_samples=top["corner_samples"], accuracy=bool(accuracy),
        corner_design=top["corner_design"], screen_samples=top["screen_samples"],
        branches=dict(branches),
    )  # fmt: skip


def _branches(c: _Checker, table: Any) -> dict[str, Any]:
    """[branches] KEY = VALUE: each a branch input of the uncertainty table and one of its values."""
    from robust_core.uncertainty import parse_branch

    if not isinstance(table, dict):
        c.err(("branches",), "must be a table of KEY = VALUE")
        return {}
    out = {}
    for k, v in table.items():
        try:
            key, value = parse_branch(f"{k}={str(v).lower() if isinstance(v, bool) else v}")
        except UserError as exc:
            c.err(("branches", k), str(exc).removeprefix("--branch "))
            continue
        out[key] = value
    return out


def _falsification(c: _Checker, names: list[str], params: list[Parameter]) -> dict[str, Any]:
    fals = _table(c.doc, "falsification", _FALS, c.err)
    p = ("falsification",)
    budget = c.number(p + ("budget",), fals.get("budget"), integer=True, default=0, minimum=0)
    optimizer = fals.get("optimizer", DEFAULT_OPTIMIZER)
    if optimizer not in OPTIMIZERS:
        known = "; ".join(f"{k} ({v})" for k, v in OPTIMIZERS.items())
        why = " (it does not run with the installed nevergrad/numpy/scipy)" if optimizer in _BROKEN else ""
        c.err(p + ("optimizer",), f"unknown optimizer {optimizer!r}{why}; known: {known}")
        optimizer = DEFAULT_OPTIMIZER
    stop = fals.get("stop_at_violation", True)
    if not isinstance(stop, bool):
        c.err(p + ("stop_at_violation",), f"must be true or false, got {stop!r}")
    which = fals.get("requirements", names)
    if not isinstance(which, list) or any(w not in names for w in which):
        c.err(p + ("requirements",), f"must list requirement names of this file ({', '.join(names)}), got {which!r}")
        which = []
    if budget and not params:
        c.err(p + ("budget",), 'falsification needs at least one [parameters."KEY"] to search over')
    wall = c.number(p + ("max_wall_s",), fals.get("max_wall_s"), minimum=0, strict=True)
    return {
        "budget": budget,
        "optimizer": optimizer,
        "stop": stop,
        "which": which,
        "restarts": c.number(p + ("restarts",), fals.get("restarts"), integer=True, default=1, minimum=1),
        "max_wall_s": None if wall is None else float(wall),
        "seed_mc": c.number(
            p + ("seed_from_montecarlo",), fals.get("seed_from_montecarlo"), integer=True, default=3, minimum=0
        ),
    }


def _rare_event(c: _Checker, names: list[str], params: list[Parameter]) -> dict[str, Any]:
    if "rare_event" not in c.doc:
        return {}
    t = _table(c.doc, "rare_event", _RARE, c.err)
    p = ("rare_event",)
    which = t.get("requirements", names)
    if not isinstance(which, list) or not which or any(w not in names for w in which):
        c.err(p + ("requirements",), f"must list requirement names of this file ({', '.join(names)}), got {which!r}")
    if not any(not q.epistemic for q in params):
        c.err(p, 'a rare-event estimate needs at least one aleatory [parameters."KEY"] with a distribution')
    cond = c.fraction(p + ("conditional_probability",), t.get("conditional_probability"), 0.1)
    return {
        "requirements": list(which) if isinstance(which, list) else [],
        "samples_per_level": c.number(
            p + ("samples_per_level",), t.get("samples_per_level"), integer=True, default=1000, minimum=10
        ),
        "conditional_probability": cond,
        "max_levels": c.number(p + ("max_levels",), t.get("max_levels"), integer=True, default=8, minimum=1),
    }


def _motion_search(c: _Checker, names: list[str], top) -> dict[str, Any]:
    if "motion_search" not in c.doc:
        return {}
    t = _table(c.doc, "motion_search", _MOTION, c.err)
    p = ("motion_search",)
    which = t.get("requirements", names)
    if not isinstance(which, list) or not which or any(w not in names for w in which):
        c.err(p + ("requirements",), f"must list requirement names of this file ({', '.join(names)}), got {which!r}")
    for k in ("max_abs_m", "max_rate_m_per_s"):
        if k not in t:
            c.err(p, f"needs {k}, a bound of the motion signal (|dz| in m, |d dz/dt| in m/s)")
    optimizer = t.get("optimizer", DEFAULT_OPTIMIZER)
    if optimizer not in OPTIMIZERS:
        c.err(p + ("optimizer",), f"unknown optimizer {optimizer!r}; known: {', '.join(OPTIMIZERS)}")
    return {
        "requirements": list(which) if isinstance(which, list) else [],
        "control_points": c.number(
            p + ("control_points",), t.get("control_points"), integer=True, default=9, minimum=2
        ),
        "max_abs_m": c.number(p + ("max_abs_m",), t.get("max_abs_m"), minimum=0, strict=True),
        "max_rate_m_per_s": c.number(p + ("max_rate_m_per_s",), t.get("max_rate_m_per_s"), minimum=0, strict=True),
        "budget": c.number(p + ("budget",), t.get("budget"), integer=True, default=20, minimum=1),
        "optimizer": optimizer,
        "duration_s": top["run_length_s"],
    }


def _synthesis(c: _Checker, names: list[str], base, fixed, top) -> dict[str, Any]:
    if "synthesis" not in c.doc:
        return {}
    t = _table(c.doc, "synthesis", _SYNTH, c.err)
    p = ("synthesis",)
    key, req = t.get("parameter"), t.get("requirement", names[0] if len(names) == 1 else None)
    if req not in names:
        c.err(p + ("requirement",), f"must name one requirement of this file ({', '.join(names)}), got {req!r}")
    lo = c.number(p + ("low",), t.get("low"))
    hi = c.number(p + ("high",), t.get("high"))
    if lo is None or hi is None:
        c.err(p, "needs low and high, the interval of the design parameter to search")
    elif not lo < hi:
        c.err(p + ("low",), f"needs low < high, got low = {lo!r}, high = {hi!r}")
    elif not isinstance(key, str):
        c.err(p + ("parameter",), f"must be a parameter key (robust scan --set KEY), got {key!r}")
    else:
        for v in (lo, hi):
            try:
                base.with_values({**fixed, key: v})
            except UserError as exc:
                c.err(p + ("parameter",), str(exc))
                break
    return {
        "parameter": key,
        "requirement": req,
        "low": lo,
        "high": hi,
        "points": c.number(p + ("points",), t.get("points"), integer=True, default=5, minimum=2),
        "refine": c.number(p + ("refine",), t.get("refine"), integer=True, default=3, minimum=0),
        "samples": c.number(p + ("samples",), t.get("samples"), integer=True, default=top["samples"] or 100, minimum=1),
    }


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
