"""``robust``: the command line of RobUSt-sim.

Each subcommand lives in its own module ``robust_cli.cmd_<name>`` exposing
``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only when their
command runs, so ``robust --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from robust_core.errors import UserError

from .options import EXIT_ERROR, EXIT_INTERRUPTED, EXIT_USAGE

COMMANDS: dict[str, str] = {
    "phantom": "write the default phantom: surface cloud (PLY) and the contact FMU's surface file",
    "plan": "plan a scan path over a point cloud (Fig. 3, eqs. 3-4)",
    "calibrate": "hand-eye and pivot calibration from simulated pose pairs (Section II.A)",
    "build": "build the three FMUs from their C sources (FMI 2.0 and 3.0)",
    "crosscheck": "the FMI cross-check folder: reference inputs, results and options per FMU",
    "scan": "co-simulate a scenario: one of the paper's scan experiments or a scenario file",
    "scenarios": "the built-in scenarios: list them, or show one's TOML to start a scenario file from",
    "analyse": "damping, margins, steady-state force and stiffness design (CasADi, python-control)",
    "reconstruct": "images, 3D reconstruction and segmentation of a scan's record",
    "accuracy": "the positioning-accuracy experiment on the gelatin phantom (Fig. 7)",
    "run": "the end-to-end job on the default phantom, ending in a report",
    "sweep": "a parameter sweep over one scenario, local or on a Dask cluster",
    "study": "verification studies: flat press, communication step, tissue calibration, moving-scan prediction",
    "verify": "requirements-based verification: STL and analysis requirements, P(violation), falsification, Sobol",
    "validate": "Monte Carlo of the paper's experiments against its statistics (validation table, error budget)",
}


def _available() -> dict[str, str]:
    out = {}
    for name, help_text in COMMANDS.items():
        if importlib.util.find_spec(f"robust_cli.cmd_{name}") is not None:
            out[name] = help_text
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="robust",
        allow_abbrev=False,
        description="RobUSt-sim: robotic ultrasound modelling and verification on FMU co-simulation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text in _available().items():
        p = sub.add_parser(name, help=help_text, description=help_text, allow_abbrev=False)
        p.set_defaults(_module=f"robust_cli.cmd_{name}")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    # Two passes: find the command (without -h, which would answer before the command's module
    # has added its arguments), then let that module add them and parse for real.
    known, _ = parser.parse_known_args([a for a in argv if a not in ("-h", "--help")])
    if not getattr(known, "command", None):
        parser.parse_args(argv)  # answers -h / a bad command itself
        parser.print_help()
        return EXIT_USAGE
    module = importlib.import_module(known._module)
    sub = next(a for a in parser._subparsers._group_actions if isinstance(a, argparse._SubParsersAction))
    command_parser = sub.choices[known.command]
    module.add_arguments(command_parser)
    _mark_required(command_parser)
    args = parser.parse_args(argv)
    previous = signal.getsignal(signal.SIGINT)
    interrupted = _watch_interrupt()
    try:
        code = int(module.run(args) or 0)
        return _interrupted(known.command) if interrupted() else code  # a swallowed Ctrl-C is still one
    except KeyboardInterrupt:
        return _interrupted(known.command)
    except UserError as exc:
        if interrupted():
            return _interrupted(known.command)
        print(f"robust {known.command}: error: {plain_numbers(str(exc))}", file=sys.stderr)
        return EXIT_ERROR
    except OSError as exc:  # a write at the edge: exists, not a folder, permission, disk full
        if interrupted():
            return _interrupted(known.command)
        from robust_core.io.outdir import os_error_message

        print(f"robust {known.command}: error: {os_error_message(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except Exception:
        # a library that caught the SIGINT and raised its own error (CasADi raises a
        # RuntimeError): still an interruption
        if interrupted():
            return _interrupted(known.command)
        raise
    finally:
        if previous is signal.default_int_handler:
            try:
                signal.signal(signal.SIGINT, previous)
            except ValueError:
                pass


def plain_numbers(message: str) -> str:
    """A message with numpy's reprs (``np.float64(0.5)``, ``np.True_``) as plain numbers: a
    library's f"{value!r}" of a numpy scalar must not reach the user as Python syntax."""
    import re

    message = re.sub(r"np\.(?:float|int|uint|complex)\d*\(([^()]*)\)", r"\1", message)
    return message.replace("np.True_", "True").replace("np.False_", "False")


def _interrupted(command: str) -> int:
    print(f"robust {command}: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED


def _watch_interrupt():
    """Remember a SIGINT (then raise KeyboardInterrupt as Python does); returns 'was there one?'."""
    from .options import SIGINT_SEEN as seen

    seen.clear()
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return lambda: False  # SIGINT ignored or handled by the host (a test runner, a shell)

    def handler(signum, frame):
        seen.append(signum)
        signal.default_int_handler(signum, frame)

    try:
        signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        return lambda: False
    return lambda: bool(seen)


def _mark_required(parser: argparse.ArgumentParser) -> None:
    """``--help`` says which options must be given."""
    for action in parser._actions:
        if action.required and action.help and not action.help.startswith("(required)"):
            action.help = f"(required) {action.help}"


if __name__ == "__main__":
    sys.exit(main())
