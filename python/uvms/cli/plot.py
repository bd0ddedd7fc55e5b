"""``uvmsctl plot LOG --out DIR``: redraw the plots of a uvms LCM log (needs the ``plot`` extra)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import EXIT_ERROR, EXIT_OK, error, note
from .extras import missing, require


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("plot", help="redraw the plots of a uvms LCM log")
    p.add_argument("log", type=Path, help="LCM log (log.lcm)")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument(
        "--agent", type=int, help="only this agent (default: all; several give the figures of sim coop)"
    )
    p.set_defaults(func=cmd_plot)
    return p


def import_plot():
    """uvms.plot, or False (after a message naming the ``plot`` extra) when matplotlib is missing."""
    if not require("plot", "plotting"):
        return False
    from .. import plot

    return plot


def plots_if_available(no_plots: bool):
    """The plotting module for a run that writes plots as a by-product: None with --no-plots, and None
    after a note (not an error: the log and summary.json are still written) when matplotlib is missing."""
    if no_plots:
        return None
    gone = missing("plot")
    if gone:
        note(
            f"no plots: {', '.join(gone)} is not installed (pip install 'uvms[plot]', then uvmsctl plot LOG)"
        )
        return None
    from .. import plot

    return plot


def cmd_plot(args: argparse.Namespace) -> int:
    if not args.log.is_file():
        error(f"log '{args.log}' does not exist")
        return EXIT_ERROR
    plot = import_plot()
    if plot is False:
        return EXIT_ERROR
    try:
        files = plot.plot_log(args.log, args.out, agent=args.agent)
    except (ValueError, OSError) as e:
        error(f"{args.log}: {e}")
        return EXIT_ERROR
    for f in files:
        print(f)
    return EXIT_OK
