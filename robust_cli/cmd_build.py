"""``robust build``: build the FMUs from their C sources (FMI 2.0 and 3.0 by default) and print
each .fmu path; also compile the C kernels a run loads (:func:`ready_kernels`)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="folder for the .fmu files (default: models/build/fmus/)"
    )
    parser.add_argument("--force", action="store_true", help="rebuild even when up to date")
    parser.add_argument(
        "--fmi",
        choices=("2", "3", "both"),
        default="both",
        help="FMI version: 2.0 into DIR, 3.0 Co-Simulation into DIR/fmi3/, or both (default)",
    )


def run(args: argparse.Namespace) -> int:
    from models.build import build_fmus
    from robust_core.io.outdir import check_out_dir

    from .options import fmi_versions

    if args.out is not None:
        check_out_dir(args.out)

    # Progress goes to stderr (from build_fmus); stdout holds only the paths, one per line,
    # so that scripts can read them.
    versions = fmi_versions(args.fmi)
    for version in versions:
        for path in build_fmus(args.out, force=args.force, fmi_version=version).values():
            print(path)
    ready_kernels()
    return 0


def ready_kernels() -> None:
    """Compile the C kernels a run loads if they are missing (the camera's ray caster, the master's
    step kernel; robust_core.native, into models/build/kernel/), so that after ``robust build`` a
    timed scan only loads them. Here, at the top, because the FMU build (models.build) knows
    nothing of the camera or the master. Without a C compiler the master's kernel raises its
    UserError naming the compiler here (the FMU build needs one too); the camera says so when used."""
    from cosim.kernel import load_kernel
    from robust_core.scene.camera_kernels import kernels

    kernels()
    load_kernel()
