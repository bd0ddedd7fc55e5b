"""Bytes and air time per slot of one agent's cooperative exchange on each encoding (README "Security
model"; the compact encoding of cpp/include/uvms/coop/compact.hpp against the LCM messages with the
authentication trailer), for the three policies, at the acoustic modem rates 64, 460 and 5400 bit/s.
Prints a Markdown table (payload only: a modem adds its own framing to either encoding):

    .venv/bin/python bench/link_budget_table.py [--compact-tag 4] [--lcm-tag 16]
"""

from __future__ import annotations

import argparse

from uvms._core import coop


def table(compact_tag: int, lcm_tag: int) -> str:
    rows = coop.exchange_link_budget(compact_tag_bytes=compact_tag, lcm_tag_bytes=lcm_tag)
    rates = sorted(rows[0]["air_s"])
    head = "| encoding | policy | tag [B] | bytes/slot | " + " | ".join(f"air @ {r} bit/s [s]" for r in rates)
    lines = [head + " |", "|" + "---|" * (4 + len(rates))]
    for r in rows:
        air = " | ".join(f"{r['air_s'][rate]:.3f}" for rate in rates)
        lines.append(f"| {r['encoding']} | {r['policy']} | {r['tag_bytes']} | {r['bytes']} | {air} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compact-tag", type=int, default=4, help="compact tag bytes (4 .. 16)")
    ap.add_argument("--lcm-tag", type=int, default=16, help="LCM trailer tag bytes (8 .. 32)")
    a = ap.parse_args()
    print(table(a.compact_tag, a.lcm_tag))


if __name__ == "__main__":
    main()
