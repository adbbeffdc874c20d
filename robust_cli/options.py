"""Options several commands share, the exit codes, and the warnings of a run.

Exit codes of every ``robust`` command (README "Exit codes"):

====  ==========================================================================================
0     done
1     error: a bad value or file, a failed run, an OS error (a path that is a file, read-only,
      disk full), an unreachable scheduler; one line on stderr, never a traceback
2     usage: the command line itself is wrong (unknown option, missing required option)
3     ``--strict`` and the run produced warnings (force above the limit, no contact, path not
      completed); every warning is printed on stderr either way
130   interrupted (Ctrl-C)
====  ==========================================================================================
"""

from __future__ import annotations

import argparse
import sys

from robust_core.errors import UserError

__all__ = [
    "add_set_option",
    "parse_sets",
    "add_strict_option",
    "report_warnings",
    "check_count",
    "fmi_versions",
    "EXIT_OK",
    "EXIT_ERROR",
    "EXIT_USAGE",
    "EXIT_WARNINGS",
    "EXIT_INTERRUPTED",
]

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_WARNINGS, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

SIGINT_SEEN: list[int] = []
"""The SIGINTs the running command received (robust_cli.main records them): a library that
catches KeyboardInterrupt and goes on (CasADi, a thread pool) must not turn Ctrl-C into a
completed run; the pipeline checks this between stages."""


def add_set_option(parser: argparse.ArgumentParser, what: str = "the run") -> None:
    """``--set KEY=VALUE`` (repeatable): a dotted key of the parameter set, SI units as its name says."""
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a parameter of {what}: a dotted key of the parameter set, SI units "
        "as its name says (e.g. contact.tissue_stiffness_N_per_m=600, impedance.Kz=100); "
        "repeatable",
    )


def parse_sets(items: list[str]) -> dict[str, str]:
    """The ``--set`` items as {key: value}; one UserError for an item without '='."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UserError(f"--set {item!r}: expected KEY=VALUE (e.g. contact.tissue_stiffness_N_per_m=600)")
        out[key.strip()] = value.strip()
    return out


def add_strict_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--strict",
        action="store_true",
        help=f"exit with code {EXIT_WARNINGS} when the run has warnings (force above "
        "safety.max_force_N, no contact, path not completed), for CI and scripts",
    )


def report_warnings(command: str, warnings: list[str], strict: bool) -> int:
    """Print each warning on stderr; the exit code: EXIT_WARNINGS if ``strict`` and any, else 0."""
    for w in warnings:
        print(f"robust {command}: warning: {w}", file=sys.stderr)
    return EXIT_WARNINGS if strict and warnings else EXIT_OK


def check_count(flag: str, value: int, lo: int, hi: int) -> None:
    """UserError unless lo <= value <= hi, naming the flag and the limit."""
    if value < lo:
        raise UserError(f"{flag} must be >= {lo}, got {value}")
    if value > hi:
        raise UserError(f"{flag} {value} is above the limit of {hi}")


def fmi_versions(choice: str) -> tuple[int, ...]:
    """The FMI versions of an ``--fmi`` choice '2' | '3' | 'both' (``robust build``, ``robust crosscheck``)."""
    return (2, 3) if choice == "both" else (int(choice),)
