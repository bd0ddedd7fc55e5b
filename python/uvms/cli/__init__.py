"""``uvmsctl``: the uvms command line.

    uvmsctl sim single|dual --out DIR [--goal X Y Z ROLL PITCH YAW] [--dt S] [--duration S] [--config FILE]
    uvmsctl sim coop --agents N --out DIR [--link PROFILE ...]   cooperative transport by N vehicles
    uvmsctl hil coop --agents N --out DIR [--link PROFILE ...]   N uvmsd in lockstep with N simulated
                                                  vehicles (over a link: through uvms-linkd)
    uvmsctl study link --out DIR [--jobs N] [--quick]  the transport over every link profile, loss and latency
    uvmsctl plot LOG --out DIR [--agent ID]       redraw the plots of any uvms LCM log
    uvmsctl summary LOG [--agent ID]              print the summary computed from a log
    uvmsctl check-config FILE...                  validate uvmsd, mission, vehicle or scenario YAML
    uvmsctl mission run|check FILE, uvmsctl demo  the supervisor (uvms.supervisor)
    uvmsctl keys generate --out FILE --agents ID...  an LCM authentication key file
    uvmsctl --version

Goals are in metres and degrees in the world frame (NED) of the shipped start, R = Rz(yaw) Ry(pitch)
Rx(roll). Exit status (uvms.cli.common): 0 done, 1 a configuration, start, goal or run error (message on
stderr), 2 a usage error or a configuration that does not validate, 3 a mission that ended without
reaching its goal, 130 interrupted. A ``sim`` or ``hil`` run that does not reach its goal exits 0 and says
so on stderr and in summary.json (reached: false).

Each command group is a module with ``add_parser(subparsers)`` (or ``add_parsers`` for a module that
adds several groups), which adds the group's parser and sets ``func`` (the handler, ``func(args) -> exit
status``) with ``set_defaults``. The group is registered by one line in ``COMMAND_GROUPS``: its module
name relative to uvms.cli (``"sim"`` is uvms.cli.sim, ``"..supervisor.cli"`` is uvms.supervisor.cli).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .common import EXIT_INTERRUPTED, EXIT_OK

#: Command groups in --help order: module names relative to uvms.cli (each with add_parser(subparsers)).
COMMAND_GROUPS = (
    "sim",
    "hil",
    "study",  # study link
    "..supervisor.cli",  # mission run|check, demo
    "plot",
    "tools",  # export, replay, status
    "summary",
    "check_config",
    "keys",
)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="uvmsctl",
        description="uvms: task-priority control of underwater vehicle-manipulator systems "
        "(README.md; configuration files: config/README.md)",
        epilog="exit status: 0 done, 1 a configuration, start, goal or run error, 2 a usage error or a "
        "configuration that does not validate, 3 a mission that ended without reaching its goal, 130 "
        "interrupted. A sim or hil run that does not reach its goal exits 0 and says so on stderr and in "
        "summary.json (reached: false).",
    )
    parser.add_argument("--version", action="version", version=f"uvmsctl (uvms) {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_GROUPS:
        module = importlib.import_module(name if name.startswith(".") else f".{name}", __name__)
        register = getattr(module, "add_parser", None) or module.add_parsers
        register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = args.func(args)
    except KeyboardInterrupt:
        print("uvmsctl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK if rc is None else int(rc)
