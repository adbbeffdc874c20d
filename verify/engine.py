"""``robust verify``: a requirements file in, a three-valued verdict out.

:func:`run_verify` runs, for the spec's scenario and uncertain parameters,

1. the nominal run (``DIR/nominal/``): each requirement's ρ, reported (a probabilistic verdict
   does not count it as a sample; a worst-case one counts it as a candidate counterexample);
2. Monte Carlo (``DIR/montecarlo/``): ``samples`` draws of the aleatory parameters, or a
   sequential plan (``samples = "auto"``, ``verify.sequential``), at each corner of the epistemic
   box (``DIR/montecarlo/corner<j>/`` when there are any): P(violation) per requirement and corner
   with exact one-sided bounds; the three worst samples of each requirement saved as replayable
   parameter files (``DIR/worst/<req>_<rank>.params.json``), the worst replayed with its trace kept
   (``DIR/worst/<req>/``);
3. falsification (``DIR/falsification/<req>/``, if a budget is set): nevergrad minimising ρ over
   the whole box, started from the nominal point, the worst samples and corners;
4. rare events (``DIR/rare_event/<req>/``, if ``[rare_event]``): subset simulation (``verify.rare``);
5. Sobol indices (``DIR/sobol/``, if ``sobol_n`` is set), flagged where unresolved;
6. parameter synthesis (``DIR/synthesis/``, if ``[synthesis]``);

then the verdict of each requirement (``verify.decide``: ``holds``, ``violated`` or
``inconclusive``), ``DIR/verdict.json`` and ``DIR/junit.xml`` (the HTML + PDF report is the
caller's: reports sit above this layer). Every replayable counterexample (a violating nominal run,
Monte Carlo sample or falsifier's point) is a parameter file under ``DIR/counterexamples/``.
Every stage runs through the sweep engine, so a rerun into the same DIR skips every finished
point; the files of an earlier verdict (counterexamples, worst samples, verdict, report) are
removed first, so none of them outlives the run that made it. A failed point is recorded with its
reason and counted by the spec's ``sample_failures`` policy (default: as a violation).

A validation spec (``experiments = "paper"``; ``robust validate`` is verify/specs/paper_validation.toml)
runs instead its experiment sets (cosim.validation.run_sets: per branch and epistemic corner, every
sample all the set's experiments) and decides each agreement requirement from the p-boxes
(verify.agreement); it writes DIR/validation.json beside the verdict.

The exit code (``verify.decide.exit_code``): 0 every requirement holds, 1 one is violated, 3 one is
inconclusive and none violated; the CLI adds 2 (a bad spec or option), 4 (the tool failed) and 130.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from robust_core.io.atomic import atomic_write_text

from .decide import Decision, combine_outer, decide_probabilistic, decide_worst_case, exit_code
from .evaluate import CosimEvaluator, Sample, encode_rho, violated, write_params_file
from .junit import junit_xml
from .methods import epistemic_corners, falsify, mc_points, monte_carlo, sobol, sobol_points
from .sequential import looks
from .spec import Spec, SpecError

__all__ = ["run_verify", "override", "VERDICT_JSON", "JUNIT_XML", "STALE_OUTPUTS", "encode_json"]

VERDICT_JSON = "verdict.json"
JUNIT_XML = "junit.xml"
STALE_OUTPUTS = ("counterexamples", "worst", VERDICT_JSON, JUNIT_XML, "verdict.html", "verdict.pdf", "error.txt")
"""An output folder's files that belong to one verdict: removed before a new run writes its own."""
N_WORST = 3


def _say(progress: bool, msg: str) -> None:
    if progress:
        print(f"[verify] {msg}", file=sys.stderr)


def override(
    spec: Spec,
    *,
    samples: int | str | None = None,
    max_samples: int | None = None,
    seed: int | None = None,
    budget: int | None = None,
    sobol_n: int | None = None,
    workers: int | None = None,
) -> Spec:
    """The spec with the command line's overrides, each checked (SpecError naming the option).
    ``samples`` may be "auto" (sequential sampling up to ``max_samples``)."""
    errors = []
    sequential = spec.sequential if samples is None else samples == "auto"
    if samples is not None and samples != "auto" and (not isinstance(samples, int) or samples <= 0):
        errors.append(f"--samples must be > 0, got {samples!r} (or 'auto': sequential sampling)")
    if max_samples is not None and max_samples <= 0:
        errors.append(f"--max-samples must be > 0, got {max_samples}")
    if max_samples is not None and not sequential:
        errors.append("--max-samples is only read with --samples auto (sequential sampling)")
    if seed is not None and seed < 0:
        errors.append(f"--seed must be >= 0, got {seed}")
    if budget is not None and budget < 0:
        errors.append(f"--budget must be >= 0, got {budget}")
    if sobol_n is not None and (sobol_n < 0 or (sobol_n & (sobol_n - 1))):
        errors.append(f"--sobol-n must be 0 or a power of 2, got {sobol_n}")
    if workers is not None and workers < 1:
        errors.append(f"--workers must be >= 1, got {workers}")
    if (budget or sobol_n) and not spec.parameters:
        errors.append(f'{spec.path}: falsification and Sobol indices need at least one [parameters."KEY"]')
    if errors:
        raise SpecError(errors)
    changes: dict[str, Any] = {
        k: v
        for k, v in (
            ("seed", seed),
            ("falsification_budget", budget),
            ("sobol_n", sobol_n),
            ("workers", workers),
            ("max_samples", max_samples),
        )
        if v is not None
    }
    if samples is not None:
        changes.update(sequential=sequential, samples=0 if sequential else samples)
    if budget and not spec.falsify:
        changes["falsify"] = tuple(spec.requirements)
    return dataclasses.replace(spec, **changes)


def run_verify(
    spec: Spec,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    progress: bool = True,
    evaluator=None,
    fmus: dict[str, Path] | None = None,
    on_run: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Verify ``spec`` into ``out_dir``; returns the verdict (also DIR/verdict.json).

    ``fmus``: the built system the co-simulations run (``models.build.build_fmus()``, called once
    by the caller: the CLI or ``verify.api``; verify itself never builds); needed unless an
    ``evaluator`` is given. A validation spec (``spec.experiments``) runs its experiment sets
    (cosim.validation.run_sets) and decides its agreement requirements (verify.agreement);
    ``on_run(done, total)`` is called after each of its runs."""
    if evaluator is None and fmus is None:
        raise TypeError("run_verify needs the built FMUs (fmus=models.build.build_fmus()) or an evaluator")
    from robust_core.io.outdir import check_out_dir

    if spec.experiments:  # its bad options (a branch, another seed in DIR) refused before a file goes
        from cosim.validation import check_sets

        check_sets(out_dir, spec.samples, fmus=fmus or {}, **_set_options(spec))
    out = check_out_dir(out_dir)  # a writable folder before any work; absolute for the workers
    for name in STALE_OUTPUTS:
        stale = out / name
        if stale.is_dir():
            shutil.rmtree(stale)
        else:
            stale.unlink(missing_ok=True)
    if spec.experiments:
        if fmus is None:
            raise TypeError("a validation spec needs the built FMUs (fmus=models.build.build_fmus())")
        v = _Verification(spec, out, None, progress)
        v.fmus, v.scheduler, v.on_run = fmus, scheduler, on_run
        return v.run()
    if evaluator is None:
        with CosimEvaluator(spec, fmus=fmus, scheduler=scheduler, progress=False) as ev:
            return _Verification(spec, out, ev, progress).run()
    return _Verification(spec, out, evaluator, progress).run()


class _Verification:
    """One run of the verification stages over one evaluator; ``run()`` returns the verdict."""

    def __init__(self, spec: Spec, out: Path, ev, progress: bool) -> None:
        self.spec, self.out, self.ev, self.progress = spec, out, ev, progress
        self.cosim = isinstance(ev, CosimEvaluator)
        self.names = list(spec.requirements)
        self.reqs: dict[str, dict[str, Any]] = {
            n: {
                "kind": r.kind,
                "formula": r.text,
                "unit": r.unit,
                "description": r.description,
                "quantifier": r.quantifier,
                "probability_threshold": r.probability_threshold,
                "confidence": r.confidence,
                "counterexamples": [],
            }
            for n, r in spec.requirements.items()
        }
        self.timings: dict[str, float] = {}
        self.seen: dict[Any, Sample] = {}
        self.nominal: Sample | None = None
        self.samples: list[Sample] = []
        self.corner_decisions: dict[str, list[Decision]] = {n: [] for n in self.names}
        self.outer: list[dict[str, Any]] = []
        self.plan: list[int] = [spec.samples]
        self.falsified: dict[str, bool] = {}
        self.rare: dict[str, Any] = {}
        self.synthesis: dict[str, Any] | None = None
        self.agreement: dict[str, Decision] = {}
        self.fmus: dict[str, Path] | None = None
        self.scheduler: str | None = None
        self.on_run: Callable[[int, int], None] | None = None

    # -- evaluation ---------------------------------------------------------------------------
    def evaluate(
        self, points: list[dict[str, Any]], folder: Path, keep: bool = False, scenario: str | None = None
    ) -> list[Sample]:
        samples = (
            self.ev(points, folder, keep) if scenario is None else self.ev(points, folder, keep, scenario=scenario)
        )
        for s in samples:
            self.seen[str(s.dir) if s.dir is not None else id(s)] = s
        return samples

    def timed(self, key: str, fn) -> None:
        t0 = time.perf_counter()
        fn()
        self.timings[key] = time.perf_counter() - t0

    def run(self) -> dict[str, Any]:
        t_start = time.perf_counter()
        spec = self.spec
        if spec.experiments:
            self.timed("validation_s", self._validation)
            self._decide()
            self.timings["total_s"] = time.perf_counter() - t_start
            return self._write()
        self.timed("nominal_s", self._nominal)
        self.timed("montecarlo_s", self._montecarlo)
        if spec.falsification_budget and spec.parameters:
            self.timed("falsification_s", self._falsification)
        if spec.rare_event:
            self.timed("rare_event_s", self._rare_events)
        if spec.sobol_n and spec.parameters:
            self.timed("sobol_s", self._sobol)
        if spec.synthesis:
            self.timed("synthesis_s", self._synthesis)
        if spec.motion_search:
            self.timed("motion_search_s", self._motion_search)
        self._decide()
        self.timings["total_s"] = time.perf_counter() - t_start
        return self._write()

    # -- stages -------------------------------------------------------------------------------
    def _nominal(self) -> None:
        nom = self.evaluate([dict(self.spec.nominal)], self.out / "nominal", True)[0]
        self.nominal = nom
        for n in self.names:
            self.reqs[n].update(
                rho_nominal=None if nom.rho is None else nom.rho[n],
                holds_nominal=not violated(nom, n),
                nominal_flags=nom.flags.get(n, []),
            )
            if violated(nom, n):
                self._counterexample(n, nom, "nominal", self.out / "counterexamples" / f"{n}_nominal.params.json")
        if nom.rho is None:
            _say(self.progress, f"nominal run FAILED: {nom.error}")
        else:
            _say(
                self.progress,
                "nominal: " + ", ".join(f"{n} rho = {_g(nom.rho[n])} {self.reqs[n]['unit']}" for n in self.names),
            )

    def _montecarlo(self) -> None:
        spec = self.spec
        corners = epistemic_corners(spec.parameters)
        m = len(corners)
        if spec.sequential:
            self.plan = looks(spec.max_samples)
        _say(
            self.progress,
            f"Monte Carlo: {'sequential, up to ' + str(spec.max_samples) if spec.sequential else spec.samples}"
            f" samples{'' if m == 1 else f' at each of {m} epistemic corners'}",
        )
        for j, corner in enumerate(corners):
            folder = self.out / "montecarlo" / ("" if m == 1 else f"corner{j}")
            samples, n_look = self._sample_corner(corner, folder, m)
            mc = monte_carlo(samples, self.names, failures=spec.sample_failures)
            entry = {
                "values": corner,
                "samples": len(samples),
                "n_failed": sum(s.rho is None for s in samples),
                "looks": self.plan[:n_look],
                "requirements": {},
            }
            for n, r in mc.items():
                req = spec.requirements[n]
                d = decide_probabilistic(
                    r.n_violations, r.n, req.probability_threshold, req.confidence, looks=len(self.plan), outer=m
                )
                self.corner_decisions[n].append(d)
                entry["requirements"][n] = {
                    "n_violations": r.n_violations,
                    "n": r.n,
                    "p_violation": r.p_violation,
                    "p_lower": d.p_lower,
                    "p_upper": d.p_upper,
                    "verdict": d.verdict,
                }
            self.outer.append(entry)
            self.samples.extend(samples)
            _write_rho_table(folder / "rho.csv", samples, self.names)
        self._montecarlo_summary()

    def _sample_corner(self, corner: dict[str, float], folder: Path, m: int) -> tuple[list[Sample], int]:
        """The Monte Carlo samples at one epistemic corner: all of them, or a sequential plan's prefix
        up to the look at which every probabilistic requirement is decided."""
        spec = self.spec
        n_max = spec.max_samples if spec.sequential else spec.samples
        points = [{**p, **corner} for p in mc_points(spec.parameters, n_max, spec.seed)]
        if not spec.sequential:
            return self.evaluate(points, folder), 1
        probabilistic = [n for n in self.names if spec.requirements[n].quantifier == "probabilistic"]
        for i, n in enumerate(self.plan, start=1):
            samples = self.evaluate(points[:n], folder)
            mc = monte_carlo(samples, self.names, failures=spec.sample_failures)
            undecided = [
                q
                for q in probabilistic
                if decide_probabilistic(
                    mc[q].n_violations,
                    mc[q].n,
                    spec.requirements[q].probability_threshold,
                    spec.requirements[q].confidence,
                    looks=len(self.plan),
                    outer=m,
                ).verdict
                == "inconclusive"
            ]
            _say(self.progress, f"  look {i}/{len(self.plan)}: {n} samples, {len(undecided)} requirement(s) undecided")
            if not undecided:
                break
        return samples, i

    def _montecarlo_summary(self) -> None:
        spec, samples = self.spec, self.samples
        mc = monte_carlo(samples, self.names, N_WORST, failures=spec.sample_failures)
        for n, r in mc.items():
            worst = r.worst[0] if r.worst else None
            flags = Counter(f for s in samples for f in s.flags.get(n, []))
            self.reqs[n].update(
                p_violation=r.p_violation,
                ci_low=r.ci_low,
                ci_high=r.ci_high,
                n_samples=r.n,
                n_violations=r.n_violations,
                n_failed=r.n_failed,
                worst_rho=None if worst is None or worst.rho is None else worst.rho[n],
                worst_values=worst.values if worst else None,
                worst_error=worst.error if worst is not None and worst.rho is None else None,
                flags=dict(flags),
            )
            bad = [s for s in r.worst if violated(s, n)]
            for rank, s in enumerate(bad):
                self._counterexample(n, s, "montecarlo", self.out / "counterexamples" / f"{n}_mc{rank}.params.json")
            if self.cosim and r.worst:
                files = [
                    str(self._params_file(self.out / "worst" / f"{n}_{rank}.params.json", s, n))
                    for rank, s in enumerate(r.worst)
                ]
                self.reqs[n]["worst_params_files"] = files
                self.reqs[n].update(self._replay(self.out / "worst" / n, files[0], n, self.reqs[n]["worst_rho"]))
            _say(
                self.progress,
                f"{n}: {r.n_violations}/{r.n} samples violate it ({r.n_failed} failed), "
                f"worst rho {_g(self.reqs[n]['worst_rho'])} {self.reqs[n]['unit']}",
            )

    def _falsification(self) -> None:
        spec = self.spec
        for n in spec.falsify:
            ranked = sorted(self.samples, key=lambda s: -math.inf if s.rho is None else s.rho[n])
            worst = [s.values for s in ranked[: spec.seed_from_montecarlo]]
            res = falsify(
                spec.parameters,
                lambda pts, folder, keep=True: self.evaluate(pts, folder, keep),
                n,
                spec.falsification_budget,
                self.out / "falsification" / n,
                optimizer=spec.optimizer,
                seed=spec.seed,
                stop_at_violation=spec.stop_at_violation,
                batch=getattr(self.ev, "workers", 2),
                start=spec.nominal,
                restarts=spec.restarts,
                max_wall_s=spec.max_wall_s,
                worst=worst,
            )
            entry = {
                "budget": res.budget,
                "n_evaluations": res.n_evaluations,
                "min_rho": res.min_rho,
                "falsified": res.falsified,
                "optimizer": spec.optimizer,
                "restarts": res.restarts,
                "stopped_by": res.stopped_by,
                "values": res.best.values if res.best else None,
                "error": res.best.error if res.best is not None and res.best.rho is None else None,
            }
            cex = None
            if res.falsified and res.best is not None:
                cex = self._counterexample(
                    n, res.best, "falsification", self.out / "counterexamples" / f"{n}.params.json"
                )
                if res.best.dir is not None:
                    entry["trace"] = str(res.best.dir)
            self.falsified[n] = res.falsified
            self.reqs[n].update(falsification=entry, counterexample=cex, falsification_min_rho=res.min_rho)
            _say(
                self.progress,
                f"{n}: falsification {'FOUND' if res.falsified else 'found no'} violation; "
                f"smallest rho {_g(res.min_rho)} in {res.n_evaluations} runs ({res.stopped_by})",
            )

    def _rare_events(self) -> None:
        from .rare import plain_mc_runs_for_bound, subset_simulation

        spec, cfg = self.spec, self.spec.rare_event
        epi_nominal = {p.key: spec.nominal[p.key] for p in spec.epistemic}
        for n in cfg["requirements"]:
            req = spec.requirements[n]
            ev = lambda pts, folder, keep=False: self.evaluate([{**epi_nominal, **p} for p in pts], folder, keep)
            r = subset_simulation(
                spec.parameters,
                ev,
                n,
                self.out / "rare_event" / n,
                seed=spec.seed,
                samples_per_level=cfg["samples_per_level"],
                conditional_probability=cfg["conditional_probability"],
                max_levels=cfg["max_levels"],
                confidence=req.confidence,
            )
            self.rare[n] = {
                **dataclasses.asdict(r),
                "epistemic_at": epi_nominal,
                "plain_mc_runs_for_same_upper_bound": plain_mc_runs_for_bound(max(r.p_upper, 1e-12), req.confidence),
            }
            _say(
                self.progress,
                f"{n}: subset simulation P(violation) = {_g(r.p_violation)} "
                f"[{_g(r.p_lower)}, {_g(r.p_upper)}] in {r.n_evaluations} runs",
            )

    def _sobol(self) -> None:
        spec = self.spec
        problem, points = sobol_points(spec.parameters, spec.sobol_n, spec.seed)
        _say(self.progress, f"Sobol: {len(points)} runs (N = {spec.sobol_n}, D = {len(spec.parameters)})")
        ss = self.evaluate(points, self.out / "sobol")
        for n, r in sobol(problem, ss, self.names, spec.sobol_n, spec.seed).items():
            self.reqs[n].update(
                sobol_first=r.first,
                sobol_total=r.total,
                sobol_first_conf=r.first_conf,
                sobol_total_conf=r.total_conf,
                sobol_n_evaluations=r.n_evaluations,
                sobol_n_failed=r.n_failed,
                sobol_unresolved=r.unresolved,
                sobol_n_base_needed=r.n_base_needed,
                # none when ρ did not vary (every index 0): no parameter is to blame
                most_sensitive=max(r.total, key=r.total.get) if any(r.total.values()) else None,
            )

    def _synthesis(self) -> None:
        from .synthesis import synthesize

        spec, cfg = self.spec, self.spec.synthesis
        req = spec.requirements[cfg["requirement"]]
        corners = epistemic_corners(spec.parameters)
        base = mc_points(spec.parameters, cfg["samples"], spec.seed)

        def decide_at(value: float) -> Decision:
            ds = []
            for j, corner in enumerate(corners):
                folder = self.out / "synthesis" / f"{cfg['parameter']}={value:.6g}" / f"corner{j}"
                samples = self.evaluate([{**p, **corner, cfg["parameter"]: value} for p in base], folder)
                r = monte_carlo(samples, [req.name], failures=spec.sample_failures)[req.name]
                ds.append(
                    decide_probabilistic(
                        r.n_violations, r.n, req.probability_threshold, req.confidence, outer=len(corners)
                    )
                )
            return combine_outer(ds)

        res = synthesize(decide_at, cfg["parameter"], req.name, cfg["low"], cfg["high"], cfg["points"], cfg["refine"])
        self.synthesis = {
            **dataclasses.asdict(res),
            "samples_per_value": cfg["samples"],
            "probability_threshold": req.probability_threshold,
            "confidence": req.confidence,
        }
        _say(
            self.progress,
            f"synthesis of {cfg['parameter']} for {req.name}: holds on "
            + (", ".join(f"[{_g(i['inner'][0])}, {_g(i['inner'][1])}]" for i in res.intervals) or "no value searched"),
        )

    def _motion_search(self) -> None:
        from .motion import falsify_motion

        spec, cfg = self.spec, self.spec.motion_search
        for n in cfg["requirements"]:
            evaluate = lambda pts, folder, keep=True, scenario=None: self.evaluate(pts, folder, keep, scenario)
            r = falsify_motion(
                evaluate,
                spec.scenario,
                n,
                self.out / "motion_search" / n,
                duration_s=cfg["duration_s"],
                control_points=cfg["control_points"],
                max_abs_m=cfg["max_abs_m"],
                max_rate_m_per_s=cfg["max_rate_m_per_s"],
                budget=cfg["budget"],
                optimizer=cfg["optimizer"],
                seed=spec.seed,
                batch=getattr(self.ev, "workers", 2),
                point=spec.nominal,
            )
            entry = {
                "n_evaluations": r.n_evaluations,
                "min_rho": r.min_rho,
                "falsified": r.falsified,
                "scenario_file": r.scenario_file,
                "knots_t_s": r.knots_t_s,
                "knots_dz_m": r.knots_dz_m,
                "bounds": {k: cfg[k] for k in ("control_points", "max_abs_m", "max_rate_m_per_s")},
                "replay": f"robust scan --scenario {r.scenario_file} --out DIR" if r.scenario_file else None,
            }
            self.reqs[n]["motion_search"] = entry
            if r.falsified:
                self.reqs[n]["counterexamples"].append(r.scenario_file)
            _say(
                self.progress,
                f"{n}: motion search {'FOUND' if r.falsified else 'found no'} violation; smallest "
                f"rho {_g(r.min_rho)} in {r.n_evaluations} runs",
            )

    def _validation(self) -> None:
        """A validation spec's experiment sets, their rows decided (verify.agreement) and
        validation.json written; every run set is an outer point of verdict.json."""
        from cosim.validation import judge_sets, run_sets, write_validation

        from .agreement import decide_rows

        spec = self.spec
        sets = run_sets(
            self.out, spec.samples, fmus=self.fmus, scheduler=self.scheduler, progress=self.on_run,
            accuracy=spec.accuracy, **_set_options(spec),
        )  # fmt: skip
        rows, envelope, branch_res = judge_sets(sets, self.out)
        unrun = set((sets.run.get("screening") or {}).get("dropped") or ())
        self.agreement = decide_rows(rows, branch_res, sets.decisive, unrun)
        write_validation(self.out, sets, rows, branch_res, envelope)
        by_key = {r["key"]: r for r in rows}
        for n, req in spec.requirements.items():
            row = by_key[req.check.statistic]
            self.reqs[n].update({k: row.get(k) for k in AGREEMENT_KEYS}, row_kind=row["kind"])
        self.outer = [
            {
                "values": {**r["config"].settings, **r["config"].epistemic},
                "role": r["config"].role,
                "plausible": r["config"].plausible,
                "samples": r["config"].samples,
                "complete_samples": len(r["good"]),
                "requirements": {},
            }
            for r in sets.decisive
        ]
        _say(self.progress, f"validation: {len(sets.results)} run sets, {sets.run['n_run_total']} runs this call")

    # -- verdicts -----------------------------------------------------------------------------
    def _decide(self) -> None:
        for n in self.names:
            self._record(n, self._decision(n))

    def _decision(self, n: str) -> Decision:
        """Requirement ``n``'s verdict: worst-case from its counterexamples, probabilistic from
        the Monte Carlo's corners, refined by subset simulation where those are inconclusive;
        agreement from the experiment sets' p-boxes (verify.agreement)."""
        spec = self.spec
        req, r = spec.requirements[n], self.reqs[n]
        if req.kind == "agreement":
            return self.agreement[req.check.statistic]
        mc = combine_outer(self.corner_decisions[n])
        if req.quantifier == "worst-case":
            found = len(r["counterexamples"])
            searched = (n in spec.falsify and spec.falsification_budget > 0) or not spec.parameters
            what = (
                f"nominal, {len(self.samples)} Monte Carlo samples"
                + (f", falsification of {r['falsification']['n_evaluations']} runs" if "falsification" in r else "")
                + (f", a motion search of {r['motion_search']['n_evaluations']} runs" if "motion_search" in r else "")
            )
            d = decide_worst_case(found, searched, what, (mc.p_lower, mc.p_upper))
        else:
            d = mc
            rare = self.rare.get(n)
            if d.verdict == "inconclusive" and rare is not None and not spec.epistemic:
                d = _rare_decision(rare, req.probability_threshold) or d
        return d

    def _record(self, n: str, d: Decision) -> None:
        """Decision ``d`` into requirement ``n``'s entry of verdict.json."""
        r = self.reqs[n]
        r.update(
            verdict=d.verdict,
            holds=d.verdict == "holds",
            p_lower=d.p_lower,
            p_upper=d.p_upper,
            samples_needed=d.samples_needed if d.verdict == "inconclusive" else None,
            samples_more=(
                max(0, d.samples_needed - min(o["samples"] for o in self.outer))
                if d.verdict == "inconclusive" and d.samples_needed is not None
                else None
            ),
            reason=d.reason,
            rare_event=self.rare.get(n),
        )
        for key in (
            "counterexample",
            "sobol_total",
            "p_violation",
            "ci_low",
            "ci_high",
            "worst_rho",
            "falsification_min_rho",
        ):
            r.setdefault(key, None)

    # long: verdict.json's keys in one literal, in the order the file shows them, so a reader finds
    # each key of the file here; split up, the file's layout would be scattered over helpers
    def _write(self) -> dict[str, Any]:
        spec = self.spec
        verdicts = [self.reqs[n]["verdict"] for n in self.names]
        warnings = Counter(k for s in self.seen.values() for k in set(s.warnings))
        verdict = {
            "spec": spec.path,
            "spec_sha256": spec.sha256,
            "scenario": spec.scenario,
            "duration_s": spec.duration_s,
            "samples": spec.samples,
            "sequential": spec.sequential,
            "max_samples": spec.max_samples if spec.sequential else None,
            "looks": self.plan if spec.sequential else None,
            "seed": spec.seed,
            "probability_threshold": spec.probability_threshold,
            "confidence": spec.confidence,
            "sample_failures": spec.sample_failures,
            "interval": "exact one-sided Clopper-Pearson bounds at each requirement's confidence (Bonferroni over "
            "sequential looks and, for the lower bound, over epistemic corners); ci_low/ci_high: the "
            "two-sided 95 % interval",
            "fixed": spec.fixed,
            "nominal": spec.nominal,
            "nominal_trace": str(self.nominal.dir) if self.nominal is not None and self.nominal.dir else None,
            "parameters": [
                {
                    "key": p.key,
                    "nature": p.nature,
                    "distribution": p.distribution,
                    "low": p.low,
                    "high": p.high,
                    **p.shape,
                    "nominal": p.nominal,
                    "source": p.to_uncertain().source,
                }
                for p in spec.parameters
            ],
            "epistemic": {"design": "corners", "points": self.outer},
            "falsification": {
                "budget": spec.falsification_budget,
                "optimizer": spec.optimizer,
                "restarts": spec.restarts,
                "max_wall_s": spec.max_wall_s,
                "seed_from_montecarlo": spec.seed_from_montecarlo,
                "stop_at_violation": spec.stop_at_violation,
            },
            "sensitivity": {
                "sobol_n": spec.sobol_n,
                "cost_runs": spec.sobol_n * (len(spec.parameters) + 2) if spec.sobol_n else 0,
            },
            "montecarlo": {
                "samples": len(self.samples),
                "n_failed": sum(s.rho is None for s in self.samples),
                "samples_per_s": (
                    len(self.samples) / self.timings["montecarlo_s"] if self.timings.get("montecarlo_s") else None
                ),
            },
            "synthesis": self.synthesis,
            "requirements": self.reqs,
            "verdicts": dict(Counter(verdicts)),
            "holds": all(v == "holds" for v in verdicts),
            "exit_code": exit_code(verdicts),
            "warnings": dict(warnings),
            "n_runs_seen": len(self.seen),
            "timings": self.timings,
            "n_runs": getattr(self.ev, "n_run", None),
            "rule": "probabilistic: violated if the lower one-sided bound on P(violation) exceeds the threshold, holds "
            "if the upper is below it, else inconclusive; worst-case: violated by any counterexample (nominal, "
            "Monte Carlo, falsification), holds if none is found in a searched box; epistemic parameters: the "
            "worst corner decides; failed runs count by sample_failures; rho in the requirement's unit, "
            '"inf"/"-inf" infinite, null not computed',
        }
        text = json.dumps(encode_json(verdict), indent=2)
        atomic_write_text(self.out / VERDICT_JSON, text)
        atomic_write_text(self.out / JUNIT_XML, junit_xml(json.loads(text)))
        return json.loads(text)

    # -- files --------------------------------------------------------------------------------
    def _params_file(self, path: Path, s: Sample, n: str) -> Path:
        return write_params_file(
            path,
            self.spec.scenario,
            self.spec.duration_s,
            s.dir,
            {
                "requirement": n,
                "rho": encode_rho(None if s.rho is None else s.rho[n]),
                "error": s.error,
                "source": str(s.dir),
            },
            point={**self.spec.fixed, **s.values},
        )

    def _counterexample(self, n: str, s: Sample, found_by: str, path: Path) -> str | None:
        """Record a counterexample of requirement n (its replayable file when co-simulated)."""
        entry = str(self._params_file(path, s, n)) if self.cosim else None
        self.reqs[n]["counterexamples"].append(entry if entry else {"found_by": found_by, "values": s.values})
        return entry

    def _replay(self, folder: Path, params_file: str, name: str, rho: float | None) -> dict[str, Any]:
        """Rerun the worst sample from its parameter file, trace kept: the check that it replays."""
        doc = json.loads(Path(params_file).read_text())
        s = self.evaluate([doc["values"]], folder, True)[0]
        got = None if s.rho is None else s.rho[name]
        return {
            "worst_trace": str(s.dir) if s.dir else None,
            "worst_replay_rho": got,
            "worst_replay_identical": (got == rho) if rho is not None else s.rho is None,
        }


def _set_options(spec: Spec) -> dict[str, Any]:
    """What a validation spec fixes of its experiment sets (cosim.validation.run_sets' options)."""
    from robust_core.uncertainty import UNCERTAIN

    return {
        "seed": spec.seed, "workers": spec.workers, "duration_s": spec.duration_s,
        "table": spec.uncertain or UNCERTAIN, "branches": spec.branches, "corners": spec.corners,
        "corner_samples": spec.corner_samples, "corner_design": spec.corner_design,
        "screen_samples": spec.screen_samples,
    }  # fmt: skip


AGREEMENT_KEYS = (
    "statistic", "paper", "median", "p05", "p95", "pbox_p05", "pbox_p95", "inside", "inside_branches",
    "evidence", "definition", "width_rel", "interval_score", "baseline_interval_score", "n_samples",
)  # fmt: skip
"""The keys of a validation row an agreement requirement's verdict.json entry carries."""


def _rare_decision(rare: dict[str, Any], threshold: float) -> Decision | None:
    """The verdict subset simulation's (approximate) bounds give where the Monte Carlo's could
    not decide; None when they straddle the threshold too."""
    lo, up = rare["p_lower"], rare["p_upper"]
    if up < threshold:
        verdict, relation = "holds", f"<= {up:.3g} <"
    elif lo > threshold:
        verdict, relation = "violated", f">= {lo:.3g} >"
    else:
        return None
    return Decision(
        verdict, lo, up, None, f"subset simulation: P(violation) {relation} {threshold:g} ({rare['interval']})"
    )


def encode_json(x: Any) -> Any:
    """``x`` as standard JSON: ±inf as "inf" / "-inf", NaN as "nan" (null stays "not computed"),
    numpy scalars as Python numbers, paths as strings."""
    import numpy as np

    if isinstance(x, dict):
        return {str(k): encode_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [encode_json(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return encode_rho(float(x))
    if isinstance(x, Path):
        return str(x)
    return x


def _g(x: float | None) -> str:
    """A number for the progress lines: 4 significant digits, inf, or "no data"."""
    if x is None:
        return "no data"
    return f"{x:.4g}" if math.isfinite(x) else ("inf" if x > 0 else ("-inf" if x < 0 else "nan"))


def _write_rho_table(path: Path, samples: list[Sample], names: list[str]) -> None:
    import csv
    import io

    keys = sorted({k for s in samples for k in s.values})
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["sample", *keys, *(f"rho_{n}" for n in names), "error"])
    for i, s in enumerate(samples):
        w.writerow(
            [
                i,
                *(repr(s.values.get(k)) for k in keys),
                *(("" if s.rho is None else repr(s.rho[n])) for n in names),
                s.error,
            ]
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, buf.getvalue())
