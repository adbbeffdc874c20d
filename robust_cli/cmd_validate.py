"""``robust validate --out DIR [--samples N] [--branch KEY=VALUE ...] [--scheduler tcp://HOST:PORT]``:
the paper's validation spec (verify/specs/paper_validation.toml, the options laid over it) run by
the verify engine: the Monte Carlo of the paper's experiments per branch of the uncertainty model
and each paper row's agreement verdict, with a progress bar; writes DIR/validation.json,
DIR/verdict.json, DIR/junit.xml, DIR/bands.npz and the report DIR/validation.html + .pdf. ``robust validate --list-uncertain`` prints the
uncertainty model (key, nature, distribution/interval/branches, source)."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from robust_core.errors import UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="validation folder (a rerun with the same seed reuses finished runs); required unless --list-uncertain",
    )
    p.add_argument(
        "--list-uncertain",
        action="store_true",
        help="print every uncertain input: key, nature, distribution/interval/branches, source; no run",
    )
    p.add_argument(
        "--branch",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="evaluate only this branch of a branch input (repeatable; booleans true/false); "
        "default: every plausible branch",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=200,
        help="Monte Carlo samples per branch; each runs the paper's 10 scans and one accuracy experiment (default 200)",
    )
    _add_design_arguments(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="send the runs to this Dask distributed scheduler instead of local workers",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="cap every run at S seconds (default: the scenarios' own lengths; for quick checks)",
    )
    p.add_argument("--no-report", action="store_true", help="skip the HTML/PDF report")


def _add_design_arguments(p: argparse.ArgumentParser) -> None:
    """The options of the epistemic design (the spec's corner_design, corners, corner_samples,
    screen_samples)."""
    p.add_argument(
        "--corners",
        type=int,
        default=None,
        help="the most epistemic vertices (--corner-design screened) or the Sobol corners (sobol) per branch "
        "for the envelope (default: the spec's, 10)",
    )
    p.add_argument(
        "--corner-design",
        choices=("screened", "sobol"),
        default=None,
        help="screened: each epistemic input at both ends of its interval, then the vertices its effects point "
        "to; sobol: a balanced two-level design (default: the spec's, screened)",
    )
    p.add_argument(
        "--screen-samples",
        type=int,
        default=None,
        metavar="N",
        help="samples at each end of each epistemic input in the screened design (default: the spec's, 4)",
    )
    p.add_argument(
        "--corner-samples",
        type=int,
        default=None,
        metavar="N",
        help="Monte Carlo samples per epistemic corner (default samples // 10, at least 2)",
    )


def _check_scheduler(address: str) -> None:
    """One clear error for a malformed or unreachable scheduler, before any run starts."""
    if not re.fullmatch(r"tcp://[^:/\s]+:\d{1,5}", address):
        raise UserError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    from distributed import Client

    try:
        with Client(address, timeout="10s"):
            pass
    except (OSError, TimeoutError) as exc:
        raise UserError(f"--scheduler {address}: cannot connect ({exc})") from None


def list_uncertain() -> None:
    """The uncertainty model as a table on stdout."""
    from cosim.validation import known_keys
    from robust_core.uncertainty import UNCERTAIN, active_entries

    on, off = active_entries(known_keys(), UNCERTAIN)
    print(f"{'key':<36} {'nature':<9} {'distribution / interval / branches':<46} source")
    for u in on:
        print(f"{u.key:<36} {u.nature:<9} {u.summary():<46} {u.source}")
        for b in u.branches:
            print(
                f"{'':<36} {'':<9} {'  = ' + str(b.value).lower() + (' plausible' if b.plausible else ' implausible'):<46}"
                f" {b.source}"
            )
    for u in off:
        print(f"{u.key:<36} {u.nature:<9} {'(inactive: not a parameter of this build)':<46} {u.source}")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from robust_core.io.run_folder import VALIDATION_JSON
    from robust_core.uncertainty import UNCERTAIN, check_table, parse_branch
    from stages.validate import validation

    check_table(UNCERTAIN)
    if args.list_uncertain:
        list_uncertain()
        return 0
    if args.out is None:
        raise UserError("--out DIR is required (or --list-uncertain)")
    branches = _checked_branches(args, parse_branch)
    from models.build import build_fmus

    fmus = build_fmus()  # the one build of the command: the validation runs this built system
    bar = tqdm(total=None, unit="run", desc="validate", dynamic_ncols=True)

    def progress(done: int, total: int) -> None:
        if bar.total != total:
            bar.total = total
        bar.n = done
        bar.refresh()

    try:
        res, paths = validation(
            args.out,
            args.samples,
            seed=args.seed,
            workers=args.workers,
            scheduler=args.scheduler,
            duration_s=args.duration,
            progress=progress,
            report=not args.no_report,
            branches=branches,
            corners=args.corners,
            corner_samples=args.corner_samples,
            corner_design=args.corner_design,
            screen_samples=args.screen_samples,
            fmus=fmus,
        )
    finally:
        bar.close()
    print(args.out / VALIDATION_JSON)
    for path in paths:
        print(path)
    _print_rows(res)
    return 0 if res["complete_samples"] else 1


def _checked_branches(args: argparse.Namespace, parse_branch) -> dict:
    """The ``--branch`` entries (key -> value) and the counts checked, before any work."""
    branches: dict = {}
    for text in args.branch:
        key, value = parse_branch(text)
        if key in branches and branches[key] != value:
            raise UserError(f"--branch {key}: given twice with different values")
        branches[key] = value
    if args.samples < 1:
        raise UserError(f"--samples must be >= 1, got {args.samples}")
    if args.corners is not None and args.corners < 0:
        raise UserError(f"--corners must be >= 0, got {args.corners}")
    if args.screen_samples is not None and args.screen_samples < 1:
        raise UserError(f"--screen-samples must be >= 1, got {args.screen_samples}")
    if args.corner_samples is not None and args.corner_samples < 1:
        raise UserError(f"--corner-samples must be >= 1, got {args.corner_samples}")
    if args.scheduler:
        _check_scheduler(args.scheduler)
    return branches


def _print_rows(res: dict) -> None:
    """Per branch its rows against the paper, the verdict and the time of each configuration."""
    g = lambda v: "n/a" if v is None else f"{v:.3g}"
    for br in res["branches"]:
        name = ", ".join(f"{k}={str(v).lower()}" for k, v in br["settings"].items()) or "(no branch inputs)"
        print(f"branch {name}{' (default)' if br['default'] else ''}{'' if br['plausible'] else ' (implausible)'}:")
        for row in br["rows"]:
            mark = "inside" if row["inside"] else "outside"
            box = "inside" if row.get("inside_pbox") else "OUTSIDE"
            print(
                f"  {row['statistic']:<44} paper {row['paper']:<6g} {g(row['median'])} [{g(row['p05'])}, "
                f"{g(row['p95'])}] {mark:<7} p-box [{g(row.get('pbox_p05'))}, {g(row.get('pbox_p95'))}] {box:<7} "
                f"IS {g(row.get('interval_score'))} (baseline {g(row.get('baseline_interval_score'))}) "
                f"{row['unit']:<3} {row['kind']}" + ("" if row["n_samples"] else f"  {row['note']}")
            )
    print("verdict (the paper's value against every plausible branch's p-box, beyond the sampling intervals):")
    for row in res["rows"]:
        evidence = "" if row.get("evidence", True) else " (calibrated: not evidence)"
        print(f"  {row['statistic']:<44} {row.get('verdict', 'n/a'):<12} {row.get('verdict_reason', '')}{evidence}")
    for t in res["timing"]:
        per = "reused" if t.get("s_per_new_sample") is None else f"{t['s_per_new_sample']:.2f} s per new sample"
        print(
            f"time {t['config']:<60} {t['role']:<6} {t['samples']:>4} samples, {t['runs_this_call']:>5} runs "
            f"this call, {t['wall_time_s']:.1f} s ({per})"
        )
