"""The link study: the standard two-vehicle transport (config/coop_2.yaml, paper section IV-C) over every
named link profile and over a sweep of loss and of latency on one of them (README, "Cooperation over a
real link").

    runs = plan(base="acoustic")            # every profile, loss 0..50 %, latency 0..2 s
    study = run_study(runs, out_dir, jobs=2, say=print)
    write_outputs(study, out_dir)           # study.md, study.json, the plots (matplotlib, the [plot] extra)

Each run is one process (a run is one core's work: the agents step in one thread) and writes its own
sub-directory with summary.json (uvms.coop.CoopRun.summary); the study gathers the figures of every run.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from . import coop
from ._core import coop as _coop
from .parallel import process_pool

LOSS_SWEEP = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
LATENCY_SWEEP_S = (0.0, 0.5, 1.0, 1.5, 2.0)
DEFAULT_BASE = "acoustic"
# --quick (tests, a first look): two profiles, two points per sweep, a few seconds of the transport
QUICK_LOSS = (0.0, 0.3)
QUICK_LATENCY_S = (0.0, 1.0)
QUICK_DURATION_S = 4.0


@dataclass(frozen=True)
class StudyRun:
    """One run of the study: a profile (sweep "profile") or the base profile with its loss or latency
    replaced (sweep "loss", "latency")."""

    name: str  # its sub-directory
    sweep: str
    link: str
    loss: float | None = None
    latency: float | None = None

    def label(self) -> str:
        if self.sweep == "loss":
            return f"{self.link}, loss {100 * self.loss:g} %"
        if self.sweep == "latency":
            return f"{self.link}, latency {self.latency:g} s"
        return self.link


def plan(
    base: str = DEFAULT_BASE,
    quick: bool = False,
    profiles: Sequence[str] | None = None,
    losses: Sequence[float] | None = None,
    latencies: Sequence[float] | None = None,
) -> list[StudyRun]:
    """The runs: every profile (with quick: ideal and the base), then the loss and latency sweeps on the
    base profile. ValueError for an unknown profile or a value out of range (coop.link_options)."""
    if profiles is None:
        profiles = tuple(dict.fromkeys(("ideal", base))) if quick else coop.link_profile_names()
    losses = losses if losses is not None else (QUICK_LOSS if quick else LOSS_SWEEP)
    latencies = latencies if latencies is not None else (QUICK_LATENCY_S if quick else LATENCY_SWEEP_S)
    runs = [StudyRun(f"profile-{p}", "profile", p) for p in profiles]
    runs += [StudyRun(f"loss-{100 * x:g}", "loss", base, loss=float(x)) for x in losses]
    runs += [StudyRun(f"latency-{x:g}", "latency", base, latency=float(x)) for x in latencies]
    for r in runs:
        coop.link_options(r.link, latency=r.latency, loss=r.loss)
    return runs


def run_one(
    run: StudyRun,
    out_dir: str | os.PathLike,
    duration: float | None = None,
    seed: int | None = None,
    config: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """One run into out_dir/<run.name>/summary.json (no log, no plots); returns the summary as written.
    The run lasts `duration` (None: the scenario's) paced by its link (coop.link_paced_duration): every
    link gets the time the mission needs over it, so that a run ends reached or in the safe hold rather
    than on its way."""
    r = coop.CoopRun(
        agents=2,
        config=config,
        duration=duration,
        link=run.link,
        loss=run.loss,
        latency=run.latency,
        seed=seed,
        link_paced=True,
    )
    r.run()
    path, _ = r.write(Path(out_dir) / run.name, plots=False)
    return json.loads(path.read_text())


def _run_job(job: tuple) -> tuple[int, dict[str, Any] | None, str | None]:
    k, run, out_dir, duration, seed, config = job
    try:
        return k, run_one(run, out_dir, duration, seed, config), None
    except (ValueError, RuntimeError) as e:  # a run that cannot start or fails: the others go on
        return k, None, f"{type(e).__name__}: {e}"


def _max(d: dict[str, float | None] | None) -> float | None:
    vals = [v for v in (d or {}).values() if v is not None]
    return max(vals) if vals else None


def _mm(x: float | None) -> float | None:
    return None if x is None else 1e3 * x


def figures(summary: dict[str, Any]) -> dict[str, Any]:
    """The study's figures of one run's summary.json: the worst agent's final error by its own estimate,
    the longest time in the object hold, the bytes sent by all agents together."""
    sent = summary.get("bytes_sent")
    return {
        "final_error_mm": _mm(_max(summary["final_position_error_m"])),
        "final_error_mrad": _mm(_max(summary["final_orientation_error_rad"])),
        "time_to_goal_s": summary["time_to_goal_s"],
        "reached": summary["reached"],
        "max_object_stretch_mm": _mm(summary.get("max_object_stretch_m")),
        "time_in_hold_s": _max(summary.get("time_in_hold_s")),
        "bytes_sent": sum(sent.values()) if sent is not None else None,
        "messages_received": sum(c["received"] for c in summary["link_counters"].values()),
        "estimate_disagreement_mm": _mm(summary.get("estimate_disagreement_m")),
        "max_estimate_disagreement_mm": _mm(summary.get("max_estimate_disagreement_m")),
        "final_mode": summary["final_mode"],
        "run_length_s": summary["steps"] * summary["dt"],
    }


def outcome(fig: dict[str, Any]) -> str:
    """How a run ended: reached (when), in the safe object hold, or neither."""
    if fig["reached"]:
        return f"reached at {fig['time_to_goal_s']:.1f} s"
    holding = sorted(a for a, m in fig["final_mode"].items() if m == "holding_object")
    if holding:
        return f"not reached, safe hold (agent {', '.join(holding)} holding the object)"
    return (
        "not reached ("
        + ", ".join(f"agent {a} {m.replace('_', ' ')}" for a, m in fig["final_mode"].items())
        + ")"
    )


def progress_line(k: int, n: int, run: StudyRun, fig: dict[str, Any] | None, err: str | None) -> str:
    """The line of the k-th finished run of n: which, its final error, reached or in the safe hold."""
    head = f"[{k:{len(str(n))}d}/{n}] {run.label()}: "
    if fig is None:
        return head + f"FAILED: {err}"
    err_mm, err_mrad = number(fig["final_error_mm"]), number(fig["final_error_mrad"])
    return head + f"final error {err_mm} mm / {err_mrad} mrad, {outcome(fig)}"


def run_study(
    runs: Sequence[StudyRun],
    out_dir: str | os.PathLike,
    jobs: int | None = None,
    duration: float | None = None,
    seed: int | None = None,
    config: str | os.PathLike | None = None,
    say: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Runs every run (in `jobs` processes, default one per core), says one line per finished run, and
    returns the study (the study.json content): per run its figures and its whole summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    n = len(runs)
    work = [
        (k, r, str(out), duration, seed, str(config) if config is not None else None)
        for k, r in enumerate(runs)
    ]
    results: dict[int, tuple[dict | None, str | None]] = {}

    def done(k: int, summ: dict | None, err: str | None) -> None:
        results[k] = (summ, err)
        if say is not None:
            say(progress_line(len(results), n, runs[k], figures(summ) if summ else None, err))

    procs = max(1, min(n, jobs or os.cpu_count() or 1))
    if procs == 1:
        for job in work:
            done(*_run_job(job))
    else:
        with process_pool(procs) as pool:
            for f in as_completed([pool.submit(_run_job, job) for job in work]):
                done(*f.result())
    entries = []
    for k, r in enumerate(runs):
        summ, err = results[k]
        entries.append(
            {
                **asdict(r),
                "label": r.label(),
                "dir": r.name,
                "error": err,
                "figures": figures(summ) if summ is not None else None,
                "summary": summ,
            }
        )
    return {
        "scenario": str(config) if config is not None else str(coop.scenario_config(2)),
        "duration_s": duration,
        "seed": seed,
        "processes": procs,
        "wall_time_s": time.perf_counter() - start,
        "runs": entries,
        "encodings": encoding_table(),
    }


def encoding_table() -> list[dict[str, Any]]:
    """Bytes and air time (8 bytes / bitrate) of what one agent sends per slot: the proposal and the scale
    of each policy, LCM with its authentication trailer and the compact encoding (uvms._core's
    exchange_link_budget, the same figures as bench/link_budget_table.py)."""
    return [
        {
            "message": f"exchange per slot, {r['policy']} policy",
            "encoding": r["encoding"],
            "bytes": int(r["bytes"]),
            "air_time_s": {f"{float(b):g}": float(t) for b, t in r["air_s"].items()},
        }
        for r in _coop.exchange_link_budget()
    ]


# --------------------------------------------------------------------------------------------- outputs
def number(x: float) -> str:
    """Three significant digits, without an exponent above 1000 (8540, not 8.54e+03)."""
    return f"{x:.0f}" if abs(x) >= 1000 else f"{x:.3g}"


def _cell(x: Any, fmt: str | None = None) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return number(x) if fmt is None else format(x, fmt)
    return str(x)


_COLUMNS = (
    "run length [s]",
    "final error [mm / mrad]",
    "time to goal [s]",
    "max object stretch [mm]",
    "time in hold [s]",
    "bytes sent",
    "estimate disagreement [mm] (end / max)",
    "end",
)


def _row(e: dict[str, Any]) -> list[str]:
    f = e["figures"]
    if f is None:
        return [e["label"], f"FAILED: {e['error']}"] + [""] * (len(_COLUMNS) - 1)
    end = (
        "reached"
        if f["reached"]
        else ("safe hold" if "holding_object" in f["final_mode"].values() else "not reached")
    )
    return [
        e["label"],
        _cell(f["run_length_s"], ".0f"),
        f"{_cell(f['final_error_mm'])} / {_cell(f['final_error_mrad'])}",
        _cell(f["time_to_goal_s"], ".1f"),
        _cell(f["max_object_stretch_mm"]),
        _cell(f["time_in_hold_s"], ".1f"),
        _cell(f["bytes_sent"]),
        f"{_cell(f['estimate_disagreement_mm'])} / {_cell(f['max_estimate_disagreement_mm'])}",
        end,
    ]


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return [
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---" for _ in header) + "|",
        *("| " + " | ".join(r) + " |" for r in rows),
    ]


SWEEP_TITLES = {
    "profile": "Link profiles",
    "loss": "Loss sweep (base profile {base})",
    "latency": "Latency sweep (base profile {base})",
}


def markdown(study: dict[str, Any], plots: Sequence[Path] = (), plot_note: str | None = None) -> str:
    """study.md: a table per sweep, the effective link of every profile, the encodings' sizes and air
    times, the plots (or why there are none)."""
    runs = study["runs"]
    base = next((e["link"] for e in runs if e["sweep"] != "profile"), DEFAULT_BASE)
    dur = (
        "the scenario's duration" if study["duration_s"] is None else f"{study['duration_s']:g} s"
    ) + " at the paper's pace, a slow link's run longer by the inverse of its stale gain"
    seed = "the scenario's link seed" if study["seed"] is None else f"link seed {study['seed']}"
    lines = [
        "# Cooperation over a real link",
        "",
        f"Two vehicles carrying one object ({study['scenario']}, paper section IV-C), {dur}, {seed}; "
        f"{len(runs)} runs in {study['processes']} processes, {study['wall_time_s']:.0f} s. Final error: "
        "the worst agent's, by its own object estimate; time in hold: the longest of the agents; bytes "
        "sent: all agents; estimate disagreement: between the agents' object estimates. Every run's "
        "summary.json is in its sub-directory (study.json has them all).",
    ]
    for sweep, title in SWEEP_TITLES.items():
        sel = [e for e in runs if e["sweep"] == sweep]
        if sel:
            lines += ["", f"## {title.format(base=base)}", ""]
            lines += _table(("run", *_COLUMNS), [_row(e) for e in sel])
    links = [
        (e["link"], e["summary"]["link"])
        for e in runs
        if e["sweep"] == "profile" and e["summary"] and "link" in e["summary"]
    ]
    if links:
        keys = list(dict.fromkeys(k for _, d in links for k in d if k != "profile"))
        lines += ["", "## Effective link parameters", ""]
        lines += _table(
            ("profile", *keys), [[name, *(_cell(d.get(k), "g") for k in keys)] for name, d in links]
        )
    enc = study["encodings"]
    if enc:
        rates = list(enc[0]["air_time_s"])
        lines += ["", "## Message sizes and air time", ""]
        lines += _table(
            ("message", "encoding", "bytes", *(f"air time at {r} bit/s [s]" for r in rates)),
            [
                [m["message"], m["encoding"], str(m["bytes"]), *(number(m["air_time_s"][r]) for r in rates)]
                for m in enc
            ],
        )
    lines += ["", "## Plots", ""]
    if plots:
        lines += [f"![{p.stem}]({p.name})" for p in plots]
    else:
        lines.append(plot_note or "No plots.")
    return "\n".join(lines) + "\n"


def plot_study(study: dict[str, Any], out_dir: str | os.PathLike) -> list[Path]:
    """link_loss.png, link_latency.png (final error and max object stretch against the swept value) and
    link_profiles.png (bars per profile); needs matplotlib (the [plot] extra)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    ok = [e for e in study["runs"] if e["figures"] is not None]
    files = []
    panels = (("final_error_mm", "final error [mm]"), ("max_object_stretch_mm", "max object stretch [mm]"))
    for sweep, key, scale, xlabel in (
        ("loss", "loss", 100.0, "loss [%]"),
        ("latency", "latency", 1.0, "latency [s]"),
    ):
        sel = [e for e in ok if e["sweep"] == sweep]
        if not sel:
            continue
        fig, axs = plt.subplots(1, 2, figsize=(10, 4))
        x = [scale * e[key] for e in sel]
        for ax, (fk, ylabel) in zip(axs, panels):
            y = [e["figures"][fk] if e["figures"][fk] is not None else float("nan") for e in sel]
            ax.plot(x, y, "o-")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
        fig.suptitle(f"Two-vehicle transport over the {sel[0]['link']} link: {sweep} sweep", fontsize=10)
        fig.tight_layout()
        path = out / f"link_{sweep}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    sel = [e for e in ok if e["sweep"] == "profile"]
    if sel:
        bars = (*panels, ("time_in_hold_s", "time in hold [s]"))
        fig, axs = plt.subplots(1, len(bars), figsize=(13, 4))
        names = [e["link"] for e in sel]
        for ax, (fk, ylabel) in zip(axs, bars):
            ax.bar(names, [e["figures"][fk] or 0.0 for e in sel])
            ax.set_ylabel(ylabel)
            ax.tick_params(axis="x", labelrotation=30, labelsize=8)
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle("Two-vehicle transport per link profile", fontsize=10)
        fig.tight_layout()
        path = out / "link_profiles.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files


def write_outputs(study: dict[str, Any], out_dir: str | os.PathLike, plots: bool = True) -> dict[str, Any]:
    """study.json, the plots (when `plots` and matplotlib is there) and study.md into out_dir; returns
    {"json": path, "markdown": path, "plots": [paths], "plot_note": text or None}."""
    out = Path(out_dir)
    files: list[Path] = []
    note = None
    if plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            note = (
                "No plots: matplotlib is not installed (pip install 'uvms[plot]'); the tables above have "
                "every figure."
            )
        else:
            files = plot_study(study, out)
    else:
        note = "No plots (--no-plots)."
    study = {**study, "plots": [p.name for p in files]}
    js = out / "study.json"
    js.write_text(json.dumps(study, indent=2) + "\n")
    md = out / "study.md"
    md.write_text(markdown(study, files, note))
    return {"json": js, "markdown": md, "plots": files, "plot_note": note}
