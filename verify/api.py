"""``verify(spec)``: the verdict as Python objects, cached so many tests share one run.

The cache key is the spec file's content, the options, the code's version (a digest of every
source file of the packages and of the FMUs' C sources, :func:`code_version`) and the SHA-256 of
each built FMU: after the code or an FMU changes, the verdict is computed anew. The run goes into
``CACHE/<key>/`` (``CACHE`` = ``$ROBUST_VERIFY_CACHE`` or ``.verify_cache`` in the current
folder) unless ``out`` is given. A finished verdict there is read back instead of rerun, and a
half-finished run resumes (the sweep engine skips finished points). Within one process the
result is also kept in memory.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["verify", "VerifyResult", "RequirementResult", "cache_dir", "cache_key", "code_version", "fmu_checksums"]


@dataclass(frozen=True)
class RequirementResult:
    name: str
    holds: bool
    """verdict == "holds"."""
    rho_nominal: float | None
    p_violation: float | None
    p_violation_lower: float | None
    """Lower end of the two-sided 95 % Clopper-Pearson interval."""
    p_violation_upper: float | None
    """Upper end of the two-sided 95 % Clopper-Pearson interval."""
    worst_rho: float | None
    counterexample: str | None
    sobol_total: dict[str, float] | None
    unit: str
    raw: dict[str, Any]
    verdict: str = "inconclusive"
    """'holds', 'violated' or 'inconclusive' (verify.decide)."""
    p_lower: float | None = None
    """One-sided lower bound on P(violation) at ``confidence``."""
    p_upper: float | None = None
    """One-sided upper bound on P(violation) at ``confidence``."""
    samples_needed: int | None = None


class VerifyResult(Mapping[str, RequirementResult]):
    """requirement name -> RequirementResult; ``holds``, ``verdict`` (verdict.json) and ``out``."""

    def __init__(self, verdict: dict[str, Any], out: Path) -> None:
        self.verdict, self.out = verdict, out
        num = lambda x: None if x is None else float(x)  # verdict.json writes infinities as "inf"
        self._reqs = {
            n: RequirementResult(
                n,
                r["holds"],
                num(r["rho_nominal"]),
                num(r["p_violation"]),
                num(r["ci_low"]),
                num(r["ci_high"]),
                num(r["worst_rho"]),
                r["counterexample"],
                r["sobol_total"],
                r["unit"],
                r,
                r.get("verdict", "holds" if r["holds"] else "violated"),
                num(r.get("p_lower")),
                num(r.get("p_upper")),
                r.get("samples_needed"),
            )
            for n, r in verdict["requirements"].items()
        }

    def __getitem__(self, name: str) -> RequirementResult:
        try:
            return self._reqs[name]
        except KeyError:
            raise KeyError(f"no requirement {name!r}; this spec has {', '.join(self._reqs)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._reqs)

    def __len__(self) -> int:
        return len(self._reqs)

    @property
    def holds(self) -> bool:
        return bool(self.verdict["holds"])


_MEMO: dict[str, VerifyResult] = {}


def cache_dir() -> Path:
    return Path(os.environ.get("ROBUST_VERIFY_CACHE", ".verify_cache"))


_CODE_PACKAGES = ("robust_core", "models", "cosim", "analysis", "verify")
_CODE_SUFFIXES = (".py", ".c", ".h", ".txt", ".toml", ".csv")


def code_version() -> str:
    """SHA-256 over the path and bytes of every source file a verdict depends on (the packages
    below the CLI and the FMUs' C sources, build outputs excluded): a checkout's version that
    needs no git."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for pkg in _CODE_PACKAGES:
        for f in sorted((root / pkg).rglob("*")):
            rel = f.relative_to(root)
            if (
                f.is_file()
                and f.suffix in _CODE_SUFFIXES
                and "build" not in rel.parts
                and "__pycache__" not in rel.parts
            ):
                h.update(str(rel).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def built_fmus() -> dict[str, Path]:
    """The FMUs the co-simulation loads, built if missing or stale: the one build of a ``verify``
    call (everything below it gets these paths)."""
    from models.build import build_fmus

    return build_fmus()


def fmu_checksums(fmus: dict[str, Path] | None = None) -> dict[str, str]:
    """SHA-256 of each FMU of ``fmus`` (default: :func:`built_fmus`)."""
    fmus = built_fmus() if fmus is None else fmus
    return {name: hashlib.sha256(Path(p).read_bytes()).hexdigest() for name, p in sorted(fmus.items())}


def cache_key(spec, fmus: dict[str, Path] | None = None) -> str:
    """The key of a verdict: spec content, the options that change it, code version, checksums of
    the FMUs ``fmus`` (default: built now) and the scenario's content."""
    from cosim.scenarios import resolve_scenario, scenario_digest

    opts = {
        "samples": spec.samples,
        "sequential": spec.sequential,
        "max_samples": spec.max_samples,
        "seed": spec.seed,
        "budget": spec.falsification_budget,
        "sobol_n": spec.sobol_n,
        "code": code_version(),
        "fmus": fmu_checksums(fmus),
        "scenario": scenario_digest(resolve_scenario(spec.scenario)),
    }  # a file can change under its path
    return hashlib.sha256((spec.sha256 + json.dumps(opts, sort_keys=True)).encode()).hexdigest()[:16]


def verify(
    spec_path: str | os.PathLike,
    out: str | os.PathLike | None = None,
    *,
    samples: int | None = None,
    seed: int | None = None,
    budget: int | None = None,
    sobol_n: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
) -> VerifyResult:
    """Verify the spec at ``spec_path`` (or read its cached verdict); see ``verify.engine``."""
    from .engine import VERDICT_JSON, override, run_verify
    from .spec import load_spec

    spec = override(load_spec(spec_path), samples=samples, seed=seed, budget=budget, sobol_n=sobol_n, workers=workers)
    fmus = built_fmus()  # the one build: the key's checksums and every co-simulation use these
    key = cache_key(spec, fmus)
    folder = Path(out) if out is not None else cache_dir() / key
    memo_key = f"{key}:{folder.resolve()}"
    if memo_key in _MEMO:
        return _MEMO[memo_key]
    vpath = folder / VERDICT_JSON
    verdict = None
    if vpath.is_file():
        try:
            prev = json.loads(vpath.read_text())
            if prev.get("spec_sha256") == spec.sha256 and prev.get("cache_key") == key:
                verdict = prev
        except ValueError:
            verdict = None
    if verdict is None:
        verdict = run_verify(spec, folder, scheduler=scheduler, progress=progress, fmus=fmus)
        verdict["cache_key"] = key
        from robust_core.io.atomic import atomic_write_text

        atomic_write_text(vpath, json.dumps(verdict, indent=2))
    result = VerifyResult(verdict, folder)
    _MEMO[memo_key] = result
    return result
