"""The scripts in examples/ run as a user runs them: from their file, with only the package installed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tornadodrone.cli import app

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(name: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, cwd=cwd,
                          timeout=900, check=False)  # fmt: skip


def test_own_controller_lands_in_spl(tmp_path):
    res = run("own_controller.py", "--episodes", "8", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.startswith("SPL: success ") and "touchdown offset" in res.stdout


def test_read_run_folder_reads_an_eval_run(tmp_path):
    out = tmp_path / "run"
    assert CliRunner().invoke(app, ["-q", "eval", "--scenario", "spl", "--episodes", "3", "--seed", "2",
                                    "--out", str(out)]).exit_code == 0  # fmt: skip
    res = run("read_run_folder.py", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "eval of agent, realism calibrated" in res.stdout and "SPL" in res.stdout and "landings" in res.stdout


@pytest.mark.slow
def test_sb3_gymnasium_trains_and_evaluates(tmp_path):
    res = run("sb3_gymnasium.py", "--steps", "200", "--episodes", "1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "after 200 steps: landed" in res.stdout


@pytest.mark.slow
def test_cflib_flies_the_emulator(tmp_path):
    res = run("cflib_emulator.py", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    lines = res.stdout.splitlines()
    assert lines[0].startswith("connected to udp://") and lines[1].startswith("hovering at z = ")
    assert float(lines[1].split("= ")[1].split()[0]) >= 0.45  # the log said it got past 0.45 m (printed to 1 mm)
    assert lines[2].startswith("landed at z = "), res.stdout[-2000:]
