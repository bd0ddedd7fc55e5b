"""``uvmsctl export | replay | status``: working with logs and with a live bus (a command group of uvms.cli).

uvmsctl export LOG --format mcap|csv --out PATH   MCAP file for Foxglove, or a directory of CSVs
uvmsctl replay LOG [--speed X] [--lcm-url URL]    publish a log into LCM (like lcm-logplayer)
uvmsctl status [--lcm-url URL] [--once]           table of every uvmsd on the bus
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

EXIT_OK, EXIT_ERROR, EXIT_USAGE = 0, 1, 2

URL_HELP = (
    "LCM URL (default: LCM's, $LCM_DEFAULT_URL or udpm multicast; on a networked machine use ttl=0 or a "
    "private network namespace, README 'Looking at a run')"
)


def _nonneg_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return v


def _positive_float(text: str) -> float:
    v = _nonneg_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


def _check_log(log: Path) -> bool:
    if not log.is_file():
        print(f"uvmsctl: error: log '{log}' does not exist", file=sys.stderr)
        return False
    return True


def cmd_export(args: argparse.Namespace) -> int:
    from .. import export

    if not _check_log(args.log):
        return EXIT_ERROR
    t0 = time.perf_counter()
    try:
        if args.format == "mcap":
            if args.out.is_dir():
                print(
                    f"uvmsctl: error: --out '{args.out}' is a directory; MCAP needs a file", file=sys.stderr
                )
                return EXIT_ERROR
            args.out.parent.mkdir(parents=True, exist_ok=True)
            c = export.export_mcap(args.log, args.out)
            print(
                f"wrote {args.out}: {c['messages']} messages on {c['channels']} channels, "
                f"{c['schemas']} JSON schemas ({time.perf_counter() - t0:.1f} s)"
            )
            if c["skipped"]:
                print(f"uvmsctl: warning: {c['skipped']} events of unknown type left out", file=sys.stderr)
        else:
            files = export.export_csv(args.log, args.out)
            print(f"wrote {len(files)} CSV files into {args.out} ({time.perf_counter() - t0:.1f} s)")
            for ch, p in sorted(files.items()):
                print(f"  {ch}: {p.name}")
    except (ValueError, OSError) as e:
        print(f"uvmsctl: error: {args.log}: {e}", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    from .. import replay

    if not _check_log(args.log):
        return EXIT_ERROR
    last = [time.monotonic()]

    def progress(n: int, t_log: float) -> None:
        now = time.monotonic()
        if now - last[0] >= args.progress_interval:
            last[0] = now
            print(f"replay: {n} messages, log time {t_log:.1f} s", flush=True)

    try:
        n = replay.replay(args.log, args.lcm_url, args.speed, progress=None if args.quiet else progress)
    except (ValueError, OSError, RuntimeError) as e:
        print(f"uvmsctl: error: {args.log}: {e}", file=sys.stderr)
        return EXIT_ERROR
    if not args.quiet:
        print(f"replay: published {n} messages of {args.log}")
    return EXIT_OK


def cmd_status(args: argparse.Namespace) -> int:
    import lcm

    from .. import status_view

    try:
        lc = lcm.LCM(args.lcm_url) if args.lcm_url else lcm.LCM()
    except (OSError, RuntimeError) as e:
        print(f"uvmsctl: error: cannot open LCM {args.lcm_url or '(default URL)'}: {e}", file=sys.stderr)
        return EXIT_ERROR
    table = status_view.StatusTable()
    status_view.subscribe(lc, table, time.monotonic, args.channel, args.state_channel)
    tty = sys.stdout.isatty() and not args.once
    start = time.monotonic()
    last_print = -math.inf
    try:
        while True:
            lc.handle_timeout(100)
            now = time.monotonic()
            if args.once:
                if now - start >= args.timeout:
                    # everything that arrived within the listening time, also what waits in the socket
                    # because this process was not scheduled to read it
                    while lc.handle_timeout(0) > 0:
                        pass
                    break
                continue
            if tty and now - last_print >= 0.5:
                sys.stdout.write("\x1b[H\x1b[J" + table.render(now) + "\n")
                sys.stdout.flush()
                last_print = now
            elif not tty and now - last_print >= args.interval:
                for a in sorted(table.rows):
                    print(table.line(a, now), flush=True)
                if not table.rows:
                    print(f"status: no daemon_status_t on {args.channel} yet", flush=True)
                last_print = now
    except KeyboardInterrupt:
        pass
    if args.once:
        if not table.rows or all(r.status is None for r in table.rows.values()):
            print(
                f"uvmsctl: error: no daemon_status_t heard on '{args.channel}' within {args.timeout:g} s",
                file=sys.stderr,
            )
            return EXIT_ERROR
        print(table.render(time.monotonic()))
    return EXIT_OK


def add_parsers(subparsers) -> None:
    p = subparsers.add_parser(
        "export",
        help="convert a uvms LCM log to MCAP (Foxglove) or CSV",
        description="MCAP: one channel per LCM channel with a JSON schema per message type, log time = LCM "
        "event time; opens in Foxglove. CSV: one file per channel, a row per message, arrays as name_0, "
        "name_1, ... and nested structs dotted.",
    )
    p.add_argument("log", type=Path, help="LCM log (log.lcm)")
    p.add_argument("--format", required=True, choices=("mcap", "csv"))
    p.add_argument("--out", required=True, type=Path, help="MCAP file, or the directory for the CSV files")
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser(
        "replay",
        help="publish an LCM log into LCM (for lcm-spy or uvmsctl status)",
        description="Publishes every event of the log on its channel, keeping the gaps between events "
        "divided by --speed (like lcm-logplayer).",
    )
    p.add_argument("log", type=Path, help="LCM log (log.lcm)")
    p.add_argument(
        "--speed", type=_nonneg_float, default=1.0, help="time scale (default 1; 0: as fast as possible)"
    )
    p.add_argument("--lcm-url", help=URL_HELP)
    p.add_argument(
        "--progress-interval", type=_positive_float, default=3.0, help="seconds between progress lines"
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_replay)

    p = subparsers.add_parser(
        "status",
        help="live table of every uvmsd on the bus",
        description="One row per vehicle from its daemon_status_t: mode, action, cooperation, object error "
        "(from vehicle_state_t), faults, cycle time mean/max, deadline misses, navigation age and "
        "rejection counters. Refreshes in place on a terminal; one line per vehicle every --interval "
        "seconds otherwise. --once: listen for --timeout seconds, print the table and exit "
        "(1 if no vehicle was heard).",
    )
    p.add_argument("--lcm-url", help=URL_HELP)
    p.add_argument("--once", action="store_true", help="print one table and exit")
    p.add_argument(
        "--timeout", type=_positive_float, default=2.0, help="--once: listening time [s] (default 2)"
    )
    p.add_argument(
        "--interval", type=_positive_float, default=5.0, help="seconds between lines when not on a terminal"
    )
    p.add_argument("--channel", default="UVMS_DAEMON_STATUS.*", help="status channel regex")
    p.add_argument(
        "--state-channel", default="UVMS_STATE.*", help="vehicle_state_t channel regex ('' to not listen)"
    )
    p.set_defaults(func=cmd_status)
