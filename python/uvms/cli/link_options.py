"""The link options of ``uvmsctl sim coop`` (and the study): a named link profile of the link model and
the numbers that override it (config/README.md, the scenario's ``link:`` block)."""

from __future__ import annotations

import argparse

from .common import error, finite_float


def add_link_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--link",
        metavar="PROFILE",
        help="link profile between the agents: ideal (the paper: every message in the same cycle), tether, "
        "optical, acoustic, acoustic-slow (config/README.md); default: the scenario's link: block",
    )
    p.add_argument(
        "--latency", type=finite_float, metavar="S", help="link latency [s] (>= 0; default: the profile's)"
    )
    p.add_argument(
        "--loss",
        type=finite_float,
        metavar="P",
        help="loss probability per message [0, 1) (default: the profile's)",
    )
    p.add_argument(
        "--bitrate",
        type=finite_float,
        metavar="BPS",
        help="link bit rate [bit/s] (>= 0, 0 unlimited; default: the profile's)",
    )
    p.add_argument("--seed", type=int, metavar="N", help="seed of the link's losses and jitter (>= 0)")


def link_arguments(args: argparse.Namespace) -> dict | None:
    """The CoopRun link arguments of the parsed options; None (after the error message naming the
    option and, for a profile, the known names) when one is out of range."""
    from .. import coop

    kw = {
        "link": args.link,
        "latency": args.latency,
        "loss": args.loss,
        "bitrate": args.bitrate,
        "seed": args.seed,
    }
    try:
        coop.link_options(**kw)
    except ValueError as e:
        error(str(e))
        return None
    return kw
