"""The wheel outside the checkout: `pip wheel .` (the same build as `pip install .`), installed into a
fresh venv without the extras, runs `uvmsctl sim single --no-plots` from any directory with the
configuration shipped inside the package; missing extras are named; UVMS_CONFIG_DIR and --config DIR
override the shipped files.

The wheel has its own build tree (build/wheel, pyproject.toml's build-dir and options: no tests, no
daemon; ./dev.sh builds in build/skbuild), so
the FIRST run of this test compiles the library and the Python module (minutes on 2 cores; with ccache
mostly cache hits); later runs only reinstall."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WHEEL_BUILD = ROOT / "build" / "wheel"


def _env() -> dict[str, str]:
    # nothing of the checkout or of the project venv may leak into the fresh venv's runs
    drop = ("PYTHONPATH", "UVMS_CONFIG_DIR", "VIRTUAL_ENV", "PYTHONHOME")
    return {k: v for k, v in os.environ.items() if k not in drop}


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    top = tmp_path_factory.mktemp("wheel")
    dist = top / "dist"
    WHEEL_BUILD.parent.mkdir(exist_ok=True)
    with open(ROOT / "build" / ".wheel.lock", "w") as lock:  # one build of this tree at a time
        fcntl.flock(lock, fcntl.LOCK_EX)
        r = subprocess.run(
            [sys.executable, "-m", "pip", "wheel", "-q", "--no-build-isolation", "--no-deps", "-w", str(dist)]
            + [str(ROOT), f"-Cbuild-dir={WHEEL_BUILD}"],
            capture_output=True,
            text=True,
            timeout=3600,
        )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    (wheel,) = dist.glob("uvms-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    env = top / "venv"
    base = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base, "-m", "venv", str(env)], check=True, timeout=300)
    r = subprocess.run(
        [str(env / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)],
        capture_output=True,
        text=True,
        timeout=1800,
        env=_env(),
        cwd=top,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return env, names, top


def run(venv, *args, cwd, env=None):
    e, _names, _top = venv
    return subprocess.run(
        [str(e / "bin" / args[0]), *args[1:]],
        capture_output=True,
        text=True,
        timeout=900,
        env=env or _env(),
        cwd=cwd,
    )


def test_wheel_contents(venv):
    _e, names, _top = venv
    assert "uvms/config/mission_single.yaml" in names and "uvms/config/coop_2.yaml" in names
    assert "uvms/config/arm7.urdf" in names and "uvms/config/README.md" in names
    assert not any(n.startswith("uvms/config/tools/") for n in names)
    assert any(n.startswith("uvms/_core") and n.endswith(".so") for n in names)
    assert "uvms/py.typed" in names and "uvms/_core/__init__.pyi" in names
    assert "uvms_msgs/vehicle_state_t.py" in names
    assert "uvms/cli/__main__.py" in names and "uvms/cli/sim.py" in names
    assert not any(n.startswith(("tests/", "uvms/tests/")) for n in names)


def test_sim_single_outside_the_checkout(venv, tmp_path):
    r = run(venv, "uvmsctl", "sim", "single", "--out", "out", "--duration", "20", "--no-plots", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["steps"] == 2000 and (tmp_path / "out" / "log.lcm").stat().st_size > 0
    # the configuration came from the installed package, not from this checkout
    e, _n, _t = venv
    r = run(venv, "python", "-c", "from uvms.paths import config_dir; print(config_dir())", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    where = Path(r.stdout.strip())
    assert where.is_relative_to(e) and where.name == "config", where


def test_core_without_the_extras(venv, tmp_path):
    code = (
        "import importlib.util as u, uvms, uvms.sim, uvms.coop, uvms.summary, uvms.cli; "
        "print([m for m in ('matplotlib', 'plotly', 'can', 'canopen') if u.find_spec(m)])"
    )
    r = run(venv, "python", "-c", code, cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr
    # without the [plot] extra a run still writes its log and summary, and says how to get the plots
    r = run(venv, "uvmsctl", "sim", "single", "--out", "o", "--duration", "1", cwd=tmp_path)
    assert r.returncode == 0 and "note: no plots" in r.stderr and "pip install 'uvms[plot]'" in r.stderr
    assert (tmp_path / "o" / "summary.json").is_file() and not list((tmp_path / "o").glob("*.png"))
    r = run(venv, "uvmsctl", "plot", str(tmp_path / "o" / "log.lcm"), "--out", "p", cwd=tmp_path)
    assert r.returncode == 1 and "pip install 'uvms[plot]'" in r.stderr, r.stderr
    r = run(venv, "python", "-c", "import uvms.hil", cwd=tmp_path)
    assert r.returncode == 1 and "pip install 'uvms[hil]'" in r.stderr, r.stderr
    r = run(venv, "uvmsctl", "hil", "coop", "--out", "h", cwd=tmp_path)
    assert r.returncode == 1 and "pip install 'uvms[hil]'" in r.stderr, r.stderr
    r = run(
        venv,
        "uvmsctl",
        "check-config",
        "--kind",
        "vehicle",
        str(ROOT / "config" / "vehicle_single.yaml"),
        cwd=tmp_path,
    )
    assert r.returncode == 0 and "OK (vehicle:" in r.stdout, r.stdout + r.stderr


def test_config_overrides(venv, tmp_path):
    mine = tmp_path / "mycfg"
    mine.mkdir()
    for f in ("mission_single.yaml", "vehicle_single.yaml", "arm7.urdf"):
        (mine / f).write_text((ROOT / "config" / f).read_text())
    args = ("uvmsctl", "sim", "single", "--duration", "2", "--no-plots", "--quiet")
    r = run(venv, *args, "--out", "a", "--config", str(mine), cwd=tmp_path)  # --config DIR
    assert r.returncode == 0, r.stderr
    env = dict(_env(), UVMS_CONFIG_DIR=str(tmp_path / "nowhere"))
    r = run(venv, *args, "--out", "b", cwd=tmp_path, env=env)
    assert r.returncode == 1 and str(tmp_path / "nowhere" / "mission_single.yaml") in r.stderr
    env["UVMS_CONFIG_DIR"] = str(mine)
    r = run(venv, *args, "--out", "c", cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
