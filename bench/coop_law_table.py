"""Regenerates the README's table of the cooperative laws (README.md, "Cooperative laws").

Runs the shipped command for both laws x {mean, weighted, projected} x {2, 3} agents (default goal,
150 s at dt = 0.01 s) and prints one Markdown row per run; the figures are the per-agent keys of
summary.json (worst agent shown; definitions in cpp/include/uvms/sim/coop_scenario.hpp AgentMetrics):

    .venv/bin/python bench/coop_law_table.py [--out out/coop_laws] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

LAWS = ("paper", "constrained")
POLICIES = ("mean", "weighted", "projected")
AGENTS = (2, 3)


def run_one(out: Path, agents: int, policy: str, law: str) -> dict:
    d = out / f"{law}_{policy}_{agents}"
    cmd = [sys.executable, "-m", "uvms.cli", "sim", "coop", "--agents", str(agents), "--policy", policy]
    cmd += ["--law", law, "--out", str(d), "--no-plots", "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if not (d / "summary.json").is_file():
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip()}")
    return json.loads((d / "summary.json").read_text())


def worst(m: dict, pick=max) -> float | None:
    vals = list(m.values())
    if any(v is None for v in vals):
        return None
    return pick(vals)


def fmt(x: float | None, spec: str) -> str:
    return "never" if x is None else format(x, spec)


def row(agents: int, policy: str, law: str, s: dict) -> str:
    ep = worst(s["final_position_error_m"]) * 1e3
    eo = worst(s["final_orientation_error_rad"]) * 1e3
    cells = [
        law,
        policy,
        str(agents),
        f"{ep:.2f} mm / {eo:.2f} mrad",
        fmt(worst(s["time_to_1cm_s"]), ".1f") + (" s" if worst(s["time_to_1cm_s"]) is not None else ""),
        fmt(worst(s["speed_ratio"], min), ".3f"),
        f"{worst(s['min_joint_margin_rad'], min):.3f} rad",
        f"{worst(s['max_tilt_rad']):.3f} rad",
        f"{worst(s['max_safety_row_violation']):.2e}",
        "yes" if s["reached"] else "no",
    ]
    return "| " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/coop_laws"), help="run directories (summary.json)")
    ap.add_argument("--jobs", type=int, default=2, help="runs in parallel (default 2)")
    args = ap.parse_args(argv)
    combos = [(n, p, law) for law in LAWS for n in AGENTS for p in POLICIES]
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as ex:
        results = list(ex.map(lambda c: run_one(args.out, *c), combos))
    print(
        "| law | policy | agents | final error (worst agent) | time to 1 cm | speed ratio | "
        "min joint margin | max tilt | worst safety-row violation [m/s, rad/s] | reached |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (n, p, law), s in zip(combos, results):
        print(row(n, p, law, s))
    return 0


if __name__ == "__main__":
    sys.exit(main())
