"""``uvmsctl study link``: the two-vehicle transport over every link profile and over a loss and a latency
sweep (uvms.study; README, "Cooperation over a real link")."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import EXIT_ERROR, EXIT_OK, EXIT_USAGE, error, make_out_dir, note, positive_float


def add_parser(subparsers) -> argparse.ArgumentParser:
    p_study = subparsers.add_parser(
        "study",
        help="studies over many simulated runs",
        description="Studies over many simulated runs, in parallel processes (README.md).",
    )
    sub = p_study.add_subparsers(dest="study", required=True, metavar="STUDY")
    p = sub.add_parser(
        "link",
        help="the two-vehicle transport over every link profile, a loss and a latency sweep",
        description="The standard two-vehicle transport (config/coop_2.yaml, paper section IV-C) over every "
        "named link profile, and on the base profile over loss 0, 10, ..., 50 % and latency 0, 0.5, ..., "
        "2 s. One process per run, each writing DIR/<run>/summary.json; then DIR/study.md (tables), "
        "DIR/study.json (everything) and the plots (with the [plot] extra).",
    )
    p.add_argument("--out", required=True, type=Path, help="output directory (created)")
    p.add_argument("--jobs", type=int, help="parallel runs (default: one per core)")
    p.add_argument(
        "--duration",
        type=positive_float,
        help="length of a run over a link at the paper's pace [s] (default: the scenario's, 150); a slower "
        "link's run is longer by the inverse of its stale gain, the common velocity's scale for the age of "
        'what is combined, at most 3600 s (README, "Cooperation over a real link")',
    )
    p.add_argument(
        "--base",
        default="acoustic",
        metavar="PROFILE",
        help="profile of the loss and latency sweeps (default acoustic)",
    )
    p.add_argument(
        "--seed", type=int, metavar="N", help="seed of the links' losses and jitter (default: the scenario's)"
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="a reduced study (ideal and the base profile, loss 0 and 30 %%, latency 0 and 1 s, 4 s runs)",
    )
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run_link_study)
    return p_study


def run_link_study(args: argparse.Namespace) -> int:
    from .. import coop, study

    if args.jobs is not None and args.jobs < 1:
        error(f"--jobs must be >= 1 (got {args.jobs})")
        return EXIT_USAGE
    try:
        coop.link_options(args.base, seed=args.seed)
        runs = study.plan(base=args.base, quick=args.quick)
    except ValueError as e:
        error(f"--base/--seed: {e}")
        return EXIT_USAGE
    if not make_out_dir(args.out):
        return EXIT_ERROR
    duration = (
        args.duration if args.duration is not None else (study.QUICK_DURATION_S if args.quick else None)
    )
    say = None if args.quiet else (lambda text: print(text, flush=True))
    if say is not None:
        say(f"link study: {len(runs)} runs into {args.out}")
    result = study.run_study(runs, args.out, jobs=args.jobs, duration=duration, seed=args.seed, say=say)
    files = study.write_outputs(result, args.out, plots=not args.no_plots)
    if files["plot_note"] and not args.no_plots:
        note(files["plot_note"])
    if say is not None:
        say(
            f"wrote {files['markdown']}, {files['json']}"
            + (f" and {len(files['plots'])} plots" if files["plots"] else "")
        )
    failed = [e["label"] for e in result["runs"] if e["error"] is not None]
    if failed:
        error(f"{len(failed)} of {len(runs)} runs failed: {', '.join(failed)} (study.json has the errors)")
        return EXIT_ERROR
    return EXIT_OK
