"""What every ``uvmsctl`` command group shares: exit codes, argument types, error output."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

#: Exit status of ``uvmsctl``: 0 the command completed, 1 a configuration, start, goal or run error
#: (message on stderr), 2 a usage error or a configuration file that does not validate
#: (``check-config``), 3 a mission that ended without reaching its goal when run with ``--strict`` (without
#: it ``sim`` and ``hil`` runs exit 0 then and say so on stderr and in summary.json, reached: false),
#: 130 interrupted (Ctrl-C).
EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_NOT_REACHED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def error(message: str) -> None:
    """``uvmsctl: error: <message>`` on stderr (the form argparse uses for usage errors)."""
    sys.stdout.flush()
    print(f"uvmsctl: error: {message}", file=sys.stderr)


def note(message: str) -> None:
    """``uvmsctl: note: <message>`` on stderr: something the user should know that is not an error."""
    sys.stdout.flush()
    print(f"uvmsctl: note: {message}", file=sys.stderr)


def add_strict_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--strict",
        action="store_true",
        help=f"exit with status {EXIT_NOT_REACHED} when the goal is not reached (default: 0, and reached: "
        "false in summary.json)",
    )


def not_reached_status(args: argparse.Namespace) -> int:
    """The exit status of a run that completed without reaching its goal."""
    return EXIT_NOT_REACHED if getattr(args, "strict", False) else EXIT_OK


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return v


def add_goal_option(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument(
        "--goal",
        nargs=6,
        type=finite_float,
        metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
        help=f"object goal: position [m] and roll pitch yaw [deg] in the world frame (default: {default})",
    )


def make_out_dir(out: Path) -> bool:
    """Creates the output directory; False (after the error message) when it cannot be created."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        error(f"cannot create output directory '{out}': {e}")
        return False
    return True
