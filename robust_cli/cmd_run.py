"""``robust run [--out DIR]``: the end-to-end job on the default phantom, ending in a report.

Default phantom -> simulated camera cloud -> path plan -> FMUs (built if needed) -> co-simulated
scan (static neck unless ``--scenario``) -> B-mode images -> reconstruction -> segmentation ->
positioning accuracy -> analysis -> DIR/report.html and DIR/report.pdf. See robust_cli.pipeline.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_set_option, add_strict_option, parse_sets, report_warnings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", metavar="DIR", type=Path, default=Path("out/run"), help="run folder (default out/run)")
    parser.add_argument("--scenario", default="static-neck", help="scenario (robust scan --list); default static-neck")
    parser.add_argument(
        "--setting", default="setting1", help="ultrasound setting preset for the images (default setting1)"
    )
    add_set_option(parser, "the scan and the analysis")
    parser.add_argument(
        "--no-paper-experiments",
        action="store_true",
        help="skip the paper's four static and six moving scans (Figs. 8-9) at the defaults",
    )
    parser.add_argument("--no-accuracy", action="store_true", help="skip the gelatin-phantom accuracy experiment")
    parser.add_argument("--no-analysis", action="store_true", help="skip the impedance-loop analysis")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="skip the stages whose outputs are complete and up to date with the same "
        "parameters (stages.json); the others run",
    )
    parser.add_argument(
        "--no-ply",
        action="store_true",
        help="skip the PLY point clouds (surface, US, multimodal, segmentation: most of the disk)",
    )
    add_strict_option(parser)


def run(args: argparse.Namespace) -> int:
    from robust_cli.pipeline import run_pipeline

    res = run_pipeline(
        args.out,
        args.scenario,
        setting=args.setting,
        values=parse_sets(args.set),
        with_paper_experiments=not args.no_paper_experiments,
        with_accuracy=not args.no_accuracy,
        with_analysis=not args.no_analysis,
        resume=args.resume,
        ply=not args.no_ply,
    )
    print(res.report_html)
    print(res.report_pdf)
    return report_warnings("run", res.warnings, args.strict)
