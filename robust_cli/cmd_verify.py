"""``robust verify SPEC.toml --out DIR``: requirements-based verification (verify/).

Exit codes (a CI can branch on them): 0 every requirement holds, 1 one is violated, 2 a bad
requirements file or option (one line per mistake, nothing written), 3 one is inconclusive and none
violated (more samples would decide it: the verdict says how many), 4 the tool itself failed (its
traceback in DIR/error.txt), 130 interrupted. ``robust verify --list-signals`` lists the signals an
STL formula may name, with their units, and the analysis quantities.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from pathlib import Path

EXIT_TOOL_FAILED = 4  # the others come from the verdict: verify.decide.exit_code

EPILOG = """exit codes: 0 every requirement holds; 1 some requirement is violated; 2 a bad spec or usage;
3 some requirement is inconclusive and none is violated; 4 the tool itself failed; 130 interrupted"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.epilog = EPILOG
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument("spec", nargs="?", type=Path, help="requirements file (TOML; see verify/spec.py)")
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="output folder (a rerun resumes; an earlier verdict's counterexamples and report are removed first)",
    )
    p.add_argument(
        "--samples",
        type=_samples,
        default=None,
        metavar="N|auto",
        help="Monte Carlo samples, or 'auto': sample until every requirement is decided (default: the spec's)",
    )
    p.add_argument(
        "--max-samples",
        type=int,
        default=None,
        metavar="N",
        help="with --samples auto: the most samples drawn (default: the spec's max_samples, 1000)",
    )
    p.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the samples and the optimiser")
    p.add_argument(
        "--budget",
        type=int,
        default=None,
        metavar="B",
        help="falsification runs per requirement (default: the spec's; 0: off)",
    )
    p.add_argument(
        "--sobol-n",
        type=int,
        default=None,
        metavar="N",
        help="Sobol base N, a power of 2 (costs N (D + 2) runs; default: the spec's; 0: off)",
    )
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the spec's, 2)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="run the co-simulations on this Dask distributed scheduler",
    )
    p.add_argument("--list-signals", action="store_true", help="list the signals and analysis quantities and exit")
    p.add_argument("--no-report", action="store_true", help="skip the HTML/PDF verdict report")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _samples(text: str) -> int | str:
    if text == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number or 'auto', got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    from robust_core.errors import UserError

    if args.list_signals:
        _list_signals()
        return 0
    spec = _checked_spec(args)
    if spec is None:
        return 2
    from models.build import build_fmus
    from verify.engine import run_verify

    try:
        fmus = build_fmus()  # the one build of the run: verify runs this built system
        verdict = run_verify(spec, args.out, scheduler=args.scheduler, progress=not args.quiet, fmus=fmus)
        if not args.no_report:
            from reports.verdict_report import write_verdict_report

            for path in write_verdict_report(args.out):
                print(path)
    except KeyboardInterrupt:
        raise
    except UserError as exc:  # a bad input found on the way (an unreachable scheduler): named, not a crash
        print(f"robust verify: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # the tool failed: one line here, the traceback in the folder
        log = Path(args.out) / "error.txt"
        try:
            log.write_text(traceback.format_exc())
        except OSError:
            log = None
        print(
            f"robust verify: error: the tool failed: {type(exc).__name__}: {exc}"
            + (f" (traceback in {log})" if log else ""),
            file=sys.stderr,
        )
        return EXIT_TOOL_FAILED
    print_verdict(verdict)
    print(args.out / "verdict.json")
    return int(verdict["exit_code"])


def _list_signals() -> None:
    """``--list-signals``: the STL signals and the analysis quantities a SPEC.toml may name."""
    from verify.analysis_req import QUANTITIES
    from verify.signals import signal_table

    print(signal_table())
    print('\nanalysis quantities (analysis = "QUANTITY >= BOUND"):')
    for name, (unit, text, _) in QUANTITIES.items():
        print(f"  {name:<20} {unit:<4} {text}")


def _checked_spec(args: argparse.Namespace):
    """The requirements with the command line's overrides and the folder checked, before any
    work; None once every error is printed (exit 2)."""
    from robust_core.errors import UserError
    from verify.spec import SpecError

    try:
        if args.spec is None:
            raise SpecError(["a requirements file SPEC.toml is required (or --list-signals)"])
        if args.out is None:
            raise SpecError(["--out DIR is required"])
        from robust_core.io.outdir import check_out_dir
        from verify.engine import override
        from verify.spec import load_spec

        spec = override(
            load_spec(args.spec),
            samples=args.samples,
            max_samples=args.max_samples,
            seed=args.seed,
            budget=args.budget,
            sobol_n=args.sobol_n,
            workers=args.workers,
        )
        check_out_dir(args.out)
        return spec
    except SpecError as exc:
        for line in exc.errors:
            print(f"robust verify: error: {line}", file=sys.stderr)
        return None
    except (UserError, OSError) as exc:
        print(f"robust verify: error: {exc}", file=sys.stderr)
        return None


def print_verdict(verdict: dict) -> None:
    """One line per requirement: verdict, bounds against the threshold, and every smallest ρ,
    rounded as the reports round (reports.fmt)."""
    from reports import fmt

    for name, r in verdict["requirements"].items():
        q = lambda x, unit=r["unit"]: fmt.quantity(x, unit)
        if r["kind"] == "agreement":
            print(
                f"{r['verdict'].upper()} {name} (agreement): paper {q(r['paper'])}, p-box [{q(r['pbox_p05'])}, "
                f"{q(r['pbox_p95'])}]; {r['reason']}"
                + ("" if r.get("evidence", True) else " (calibrated: not evidence)")
            )
            continue
        rhos = [f"nominal {q(r['rho_nominal'])}", f"worst sample {q(r['worst_rho'])}"]
        if r.get("falsification_min_rho") is not None:
            rhos.append(f"falsifier {q(r['falsification_min_rho'])}")
        need = r.get("samples_needed")
        print(
            f"{r['verdict'].upper()} {name} ({r['quantifier']}): P(violation) in [{fmt.prob(r['p_lower'])}, "
            f"{fmt.prob(r['p_upper'])}] (one-sided {fmt.sig(100 * r['confidence'])} %) vs "
            f"{fmt.prob(r['probability_threshold'])}"
            f"; rho {', '.join(rhos)}"
            + (f"; about {need} samples would decide it" if need else "")
            + f"; {len(r.get('counterexamples') or [])} counterexample(s)"
        )
    n = verdict.get("n_runs_seen")
    for kind, k in sorted((verdict.get("warnings") or {}).items(), key=lambda kv: (-kv[1], kv[0])):
        print(f"warning {kind}: {k}" + (f" of {n} runs" if n else " runs"))
