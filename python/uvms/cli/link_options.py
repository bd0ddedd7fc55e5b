"""The link options of ``uvmsctl sim coop`` (and the study): a named link profile of the link model and
the numbers that override it (config/README.md, the scenario's ``link:`` block)."""

from __future__ import annotations

import argparse

from .common import error, finite_float


def add_link_options(
    p: argparse.ArgumentParser, default: str = "the scenario's link: block", same_cycle: bool = True
) -> None:
    ideal = "the paper: every message in the same cycle" if same_cycle else "no delay, no loss"
    p.add_argument(
        "--link",
        metavar="PROFILE",
        help=f"link profile between the agents: ideal ({ideal}), tether, optical, acoustic, acoustic-slow "
        f"(config/README.md); default: {default}",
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


def link_params(args: argparse.Namespace, policy: str = "weighted"):
    """The link parameters of --link with its overrides, as every daemon and uvms-linkd apply them
    (uvms._core.coop.apply_link_overrides); None without --link. ValueError names the option."""
    from .. import coop
    from .._core import coop as _coop

    coop.link_options(args.link, args.latency, args.loss, args.bitrate, args.seed)  # ranges, names
    if args.link is None:
        if any(v is not None for v in (args.latency, args.loss, args.bitrate, args.seed)):
            raise ValueError("--latency, --loss, --bitrate and --seed need --link PROFILE")
        return None
    neg = lambda v: -1 if v is None else v  # noqa: E731 - "not overridden" for the binding
    return _coop.apply_link_overrides(
        _coop.link_profile(args.link),
        neg(args.latency),
        neg(args.loss),
        neg(args.bitrate),
        neg(args.seed),
        policy,
    )
