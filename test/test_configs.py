"""Every shipped config runs as `hic run` starts it (the README's commands), and ends ok."""

from __future__ import annotations

import pathlib
import re
import subprocess

import pytest
import yaml

from hic_common.testing import PYTHON

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "config").glob("*.yaml"))


def test_configs_are_installed_with_the_package_too():
    from hic_common.testing import share

    installed = sorted(p.name for p in (share("hic_tools") / "config").glob("*.yaml"))
    assert installed == [p.name for p in CONFIGS]


@pytest.mark.parametrize("config", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_config_runs_and_ends_ok(config, tmp_path):
    r = subprocess.run([PYTHON, "-m", "hic_tools.cli", "run", str(config), "--duration", "0.3", "--quiet",
                        "--logdir", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "result                ok" in r.stdout, r.stdout
    reached = float(re.search(r"sim time reached\s+([0-9.]+) s", r.stdout).group(1))
    sections = (yaml.safe_load(config.read_text()) or {}).values()
    if any(((v or {}).get("ros__parameters") or {}).get("interface") == "franka" for v in sections):
        # the robot's clock, not the run's: the loop ends at the first state at or past 0.3 s, later when the robot's
        # clock jumped over it (a stall of the loop: issue 25's burst; the summary shows it beside the cycles seen)
        assert reached >= 0.3, r.stdout
    else:
        assert reached == 0.3, r.stdout
    assert "runaway" not in r.stdout, r.stdout
