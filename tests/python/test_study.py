"""The link options of `uvmsctl sim coop` and the link study (`uvmsctl study link`, uvms.study)."""

from __future__ import annotations

import json
import re

import pytest
from uvms import coop, study
from uvms.cli import main


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--link", "carrier-pigeon", "unknown link profile 'carrier-pigeon' (known: ideal, tether"),
        ("--loss", "1", "loss must be a probability in [0, 1), got 1.0"),
        ("--loss", "-0.1", "loss must be a probability in [0, 1)"),
        ("--latency", "-0.5", "latency must be a finite number of seconds >= 0, got -0.5"),
        ("--bitrate", "-64", "bitrate must be a finite number of bit/s >= 0"),
        ("--seed", "-1", "seed must be >= 0"),
    ],
)
def test_sim_coop_link_options_validated(tmp_path, capsys, option, value, message):
    out = tmp_path / "x"
    assert main(["sim", "coop", "--out", str(out), "--link", "acoustic", option, value, "--quiet"]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()  # refused before anything is written


def test_sim_coop_link_option_types(tmp_path):
    for option, value in (("--loss", "nan"), ("--latency", "inf"), ("--seed", "1.5"), ("--bitrate", "fast")):
        with pytest.raises(SystemExit) as e:
            main(["sim", "coop", "--out", str(tmp_path / "y"), option, value])
        assert e.value.code == 2


def test_study_link_options_validated(tmp_path, capsys):
    assert main(["study", "link", "--out", str(tmp_path / "a"), "--base", "smoke-signals", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "unknown link profile 'smoke-signals'" in err and "acoustic-slow" in err
    assert main(["study", "link", "--out", str(tmp_path / "b"), "--jobs", "0", "--quiet"]) == 2
    assert "--jobs must be >= 1" in capsys.readouterr().err
    assert main(["study", "link", "--out", str(tmp_path / "c"), "--seed", "-3", "--quiet"]) == 2
    assert "seed must be >= 0" in capsys.readouterr().err


def test_link_options_are_the_scenario_options():
    assert coop.link_options() == {}
    assert coop.link_options("tether", latency=0.2, loss=0.0, bitrate=0.0, seed=0) == {
        "link_profile": "tether",
        "link_latency_s": 0.2,
        "link_loss": 0.0,
        "link_bitrate_bps": 0.0,
        "link_seed": 0,
    }
    assert set(coop.link_profile_names()) >= {"ideal", "tether", "optical", "acoustic", "acoustic-slow"}


def test_plan_full_and_quick():
    runs = study.plan()
    names = [r.name for r in runs]
    assert names[: len(coop.link_profile_names())] == [f"profile-{p}" for p in coop.link_profile_names()]
    assert [r.loss for r in runs if r.sweep == "loss"] == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    assert [r.latency for r in runs if r.sweep == "latency"] == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert all(r.link == "acoustic" for r in runs if r.sweep != "profile")
    assert "loss-30" in names and "latency-1.5" in names and len(set(names)) == len(names)
    quick = study.plan(base="optical", quick=True)
    assert [r.name for r in quick] == [
        "profile-ideal",
        "profile-optical",
        "loss-0",
        "loss-30",
        "latency-0",
        "latency-1",
    ]
    assert quick[3].label() == "optical, loss 30 %" and quick[5].label() == "optical, latency 1 s"
    with pytest.raises(ValueError, match="unknown link profile"):
        study.plan(base="semaphore")
    with pytest.raises(ValueError, match="loss"):
        study.plan(losses=[0.0, 1.0])


def test_link_paced_duration():
    assert coop.link_paced_duration(150.0, 1.0) == 150.0  # the paper's pace: as configured
    assert coop.link_paced_duration(150.0, 1.0 / 3.0) == 450.0
    assert coop.link_paced_duration(150.0, 0.0832639) == 1802.0  # whole seconds, rounded up
    assert coop.link_paced_duration(150.0, 0.001) == coop.MAX_PACED_DURATION_S
    assert coop.link_paced_duration(5000.0, 0.5) == 5000.0  # never shorter than asked
    for bad in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="stale_gain must be in"):
            coop.link_paced_duration(150.0, bad)


def test_link_paced_run_lasts_what_its_link_needs():
    for link, gain in (("ideal", 1.0), ("acoustic", None)):
        r = coop.CoopRun(link=link, duration=10.0, link_paced=True)
        g = r.scenario.link_description()["stale_gain"]
        assert g == gain if gain is not None else g < 1.0
        assert r.scenario.total_steps * r.scenario.dt == pytest.approx(coop.link_paced_duration(10.0, g))
    assert coop.CoopRun(link="acoustic", duration=10.0).scenario.total_steps == 1000  # not paced


def _fake_summary(error_m: float, reached: bool, modes: tuple[str, str], received: int) -> dict:
    return {
        "final_position_error_m": {"1": error_m, "2": error_m / 2},
        "final_orientation_error_rad": {"1": 2e-3, "2": 1e-3},
        "time_to_goal_s": 90.0 if reached else None,
        "reached": reached,
        "final_mode": {"1": modes[0], "2": modes[1]},
        "link_counters": {"1": {"received": received}, "2": {"received": received + 1}},
        "link": {"profile": "acoustic", "latency_s": 0.5, "bitrate_bps": 460.0, "tdma": True},
        "time_in_hold_s": {"1": 0.0, "2": 12.5},
        "bytes_sent": {"1": 100, "2": 120},
        "max_object_stretch_m": 0.004,
        "estimate_disagreement_m": 0.001,
        "max_estimate_disagreement_m": 0.002,
        "steps": 45000,
        "dt": 0.01,
    }


def _fake_study() -> dict:
    runs = [
        study.StudyRun("profile-acoustic", "profile", "acoustic"),
        study.StudyRun("loss-0", "loss", "acoustic", loss=0.0),
        study.StudyRun("loss-30", "loss", "acoustic", loss=0.3),
        study.StudyRun("latency-0", "latency", "acoustic", latency=0.0),
        study.StudyRun("latency-1", "latency", "acoustic", latency=1.0),
    ]
    summaries = [
        _fake_summary(0.003, True, ("cooperating", "cooperating"), 50),
        _fake_summary(0.002, True, ("cooperating", "cooperating"), 60),
        _fake_summary(0.5, False, ("holding_object", "holding_object"), 30),
        _fake_summary(0.002, True, ("cooperating", "cooperating"), 60),
        None,  # a run that failed
    ]
    entries = []
    for r, s in zip(runs, summaries):
        entries.append(
            {
                "name": r.name,
                "sweep": r.sweep,
                "link": r.link,
                "loss": r.loss,
                "latency": r.latency,
                "label": r.label(),
                "dir": r.name,
                "error": None if s else "RuntimeError: boom",
                "figures": study.figures(s) if s else None,
                "summary": s,
            }
        )
    return {
        "scenario": "coop_2.yaml",
        "duration_s": 4.0,
        "seed": 3,
        "processes": 2,
        "wall_time_s": 1.0,
        "runs": entries,
        "encodings": study.encoding_table(),
    }


def test_figures_and_outcome():
    f = study.figures(_fake_summary(0.003, False, ("holding_object", "fading_out"), 7))
    assert f["final_error_mm"] == pytest.approx(3.0) and f["final_error_mrad"] == pytest.approx(2.0)
    assert f["time_in_hold_s"] == 12.5 and f["bytes_sent"] == 220 and f["messages_received"] == 15
    assert f["max_object_stretch_mm"] == pytest.approx(4.0)
    assert study.outcome(f) == "not reached, safe hold (agent 1 holding the object)"
    f["final_mode"]["1"] = "fading_in"
    assert study.outcome(f) == "not reached (agent 1 fading in, agent 2 fading out)"
    run = study.StudyRun("loss-30", "loss", "acoustic", loss=0.3)
    line = study.progress_line(
        3, 16, run, study.figures(_fake_summary(0.003, True, ("cooperating",) * 2, 1)), None
    )
    assert line == "[ 3/16] acoustic, loss 30 %: final error 3 mm / 2 mrad, reached at 90.0 s"
    assert (
        study.progress_line(1, 2, run, None, "ValueError: x")
        == "[1/2] acoustic, loss 30 %: FAILED: ValueError: x"
    )


def test_markdown_tables_of_a_study():
    md = study.markdown(_fake_study(), plot_note="No plots: test.")
    lines = md.splitlines()
    assert "## Link profiles" in lines and "## Loss sweep (base profile acoustic)" in lines
    assert "## Latency sweep (base profile acoustic)" in lines
    assert "| acoustic | 450 | 3 / 2 | 90.0 | 4 | 12.5 | 220 | 1 / 2 | reached |" in lines
    assert "| acoustic, loss 30 % | 450 | 500 / 2 | — | 4 | 12.5 | 220 | 1 / 2 | safe hold |" in lines
    assert any(line.startswith("| acoustic, latency 1 s | FAILED: RuntimeError: boom") for line in lines)
    assert "| profile | latency_s | bitrate_bps | tdma |" in lines
    assert "| acoustic | 0.5 | 460 | True |" in lines
    assert any(line.startswith("| exchange per slot, weighted policy | compact |") for line in lines)
    assert lines[-1] == "No plots: test."


def test_outputs_of_a_study(tmp_path):
    pytest.importorskip("matplotlib")
    files = study.write_outputs(_fake_study(), tmp_path)
    assert [p.name for p in files["plots"]] == ["link_loss.png", "link_latency.png", "link_profiles.png"]
    assert all(p.stat().st_size > 0 for p in files["plots"])
    js = json.loads((tmp_path / "study.json").read_text())
    assert js["plots"] == ["link_loss.png", "link_latency.png", "link_profiles.png"]
    assert "![link_loss](link_loss.png)" in (tmp_path / "study.md").read_text()


def test_quick_study_end_to_end(tmp_path, capsys):
    out = tmp_path / "study"
    assert (
        main(["study", "link", "--out", str(out), "--quick", "--jobs", "2", "--seed", "5", "--no-plots"]) == 0
    )
    printed = capsys.readouterr().out.splitlines()
    runs = study.plan(quick=True)
    progress = [line for line in printed if line.startswith("[")]
    assert len(progress) == len(runs)
    ends = r"(reached at [0-9.]+ s|not reached, safe hold \(|not reached \()"
    assert all(re.search(r"final error [0-9.]+ mm / [0-9.]+ mrad, " + ends, line) for line in progress)
    assert {line.split("] ")[1].split(":")[0] for line in progress} == {r.label() for r in runs}
    js = json.loads((out / "study.json").read_text())
    assert set(js) >= {"scenario", "duration_s", "seed", "processes", "runs", "encodings", "plots"}
    assert js["duration_s"] == study.QUICK_DURATION_S and js["seed"] == 5 and js["plots"] == []
    assert [e["name"] for e in js["runs"]] == [r.name for r in runs]
    for e in js["runs"]:
        assert e["error"] is None, e["error"]
        summ = json.loads((out / e["name"] / "summary.json").read_text())
        assert summ == e["summary"]
        for key in (
            "link",
            "time_in_hold_s",
            "max_object_stretch_m",
            "bytes_sent",
            "estimate_disagreement_m",
        ):
            assert key in summ, key
        assert summ["link"]["profile"] == e["link"]
        assert set(e["figures"]) >= {
            "final_error_mm",
            "max_object_stretch_mm",
            "time_in_hold_s",
            "bytes_sent",
        }
    by = {e["name"]: e for e in js["runs"]}
    assert by["loss-30"]["summary"]["link"]["loss"] == pytest.approx(0.3)
    assert by["latency-1"]["summary"]["link"]["latency_s"] == pytest.approx(1.0)
    # a lossier link never delivers more (the same seed, the same messages sent)
    assert by["loss-30"]["figures"]["messages_received"] <= by["loss-0"]["figures"]["messages_received"]
    md = (out / "study.md").read_text().splitlines()
    results = [line for line in md if line.rstrip().endswith(("reached |", "safe hold |"))]  # run rows
    for r in runs:
        assert sum(line.startswith(f"| {r.label()} |") for line in results) == 1, r.label()
    assert md[-1] == "No plots (--no-plots)."


def test_same_seed_same_summary():
    def summary(seed: int) -> dict:
        # optical: 20 messages per second and agent, so that 40 % loss draws differ between seeds
        r = coop.CoopRun(agents=2, duration=3.0, link="optical", loss=0.4, seed=seed)
        r.run()
        s = r.summary()
        s.pop("wall_time_s")
        return s

    a, b = summary(11), summary(11)
    assert a == b
    assert a["link"]["seed"] == 11
    assert summary(12)["link_counters"] != a["link_counters"]  # the seed does draw the losses


def test_sim_coop_link_report(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["sim", "coop", "--out", str(out), "--duration", "3", "--no-plots", "--link", "optical"]
    assert main(args + ["--latency", "0.2", "--loss", "0.1", "--bitrate", "20000", "--seed", "4"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["link"]["profile"] == "optical"
    assert s["link"]["latency_s"] == pytest.approx(0.2) and s["link"]["loss"] == pytest.approx(0.1)
    assert s["link"]["bitrate_bps"] == pytest.approx(20000) and s["link"]["seed"] == 4
    assert set(s["time_in_hold_s"]) == set(s["bytes_sent"]) == {"1", "2"}
    assert all(v > 0 for v in s["bytes_sent"].values())
    assert s["max_object_stretch_m"] >= 0 and s["max_estimate_disagreement_m"] >= s["estimate_disagreement_m"]
    text = capsys.readouterr().out
    assert "link optical (" in text and "bytes sent" in text and "max object stretch" in text


def test_study_link_is_a_command_group():
    from uvms.cli import COMMAND_GROUPS

    assert "study" in COMMAND_GROUPS
    with pytest.raises(SystemExit) as e:
        main(["study", "--help"])
    assert e.value.code == 0


def test_sim_coop_paces_the_scenarios_duration_by_the_link(tmp_path):
    # --duration is taken as given; without it the scenario's 150 s are paced by the link (acoustic: x3).
    given, paced = tmp_path / "given", tmp_path / "paced"
    common = ["sim", "coop", "--link", "acoustic", "--no-plots", "--quiet"]
    assert main([*common, "--duration", "3", "--out", str(given)]) == 0
    s = json.loads((given / "summary.json").read_text())
    assert s["steps"] == 300 and not s["reached"]
    assert main([*common, "--out", str(paced)]) == 0
    s = json.loads((paced / "summary.json").read_text())
    assert s["steps"] * s["dt"] == pytest.approx(450.0) and s["reached"]
    assert s["max_object_stretch_m"] < 0.01
