"""Conventions: --version, python -m tornadodrone, logging flags, plain progress off a terminal, cflib's cache."""

import logging
import os
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

import tornadodrone
from tornadodrone.cli import app
from tornadodrone.paths import cflib_cache_dir
from tornadodrone.progress import PlainProgress

ROOT = Path(__file__).resolve().parents[1]


def test_version_everywhere():
    res = CliRunner().invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"tornado {tornadodrone.__version__}"
    assert tornadodrone.__version__[0].isdigit()
    mod = subprocess.run([sys.executable, "-m", "tornadodrone", "--version"], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)  # fmt: skip
    assert mod.returncode == 0 and mod.stdout.strip() == f"tornado {tornadodrone.__version__}"


def test_verbose_logs_info_and_quiet_hides_warnings(tmp_path):
    runner = CliRunner()
    prof = tmp_path / "p.yaml"
    prof.write_text("name: p\n")
    res = runner.invoke(app, ["--verbose", "check", str(prof)])
    assert res.exit_code == 0
    assert logging.getLogger("tornadodrone").getEffectiveLevel() == logging.DEBUG
    runner.invoke(app, ["--quiet", "check", str(prof)])
    assert logging.getLogger().level == logging.ERROR
    log = logging.getLogger("tornadodrone.test")
    res = runner.invoke(app, ["check", str(prof)])  # default: warnings and worse only
    assert logging.getLogger().level == logging.WARNING and not log.isEnabledFor(logging.INFO)


def test_plain_progress_prints_lines_and_completes(capsys):
    bar = PlainProgress()
    with bar:
        task = bar.add_task("LMPL", total=600)
        for t in range(1, 213):  # every episode ended at step 212
            bar.update(task, completed=t)
        bar.update(task, completed=600)  # the caller completes a scenario that ended early
    lines = capsys.readouterr().err.splitlines()
    assert 2 <= len(lines) <= 12
    assert lines[-1].startswith("LMPL: 600/600 steps done")


def test_eval_off_a_terminal_prints_plain_progress_lines(tmp_path):
    res = CliRunner().invoke(app, ["eval", "--scenario", "spl", "--episodes", "2", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "SPL: 600/600 steps done" in res.output  # completed although the episodes ended earlier


def test_cflib_cache_folder_takes_the_toc_without_a_warning(tmp_path, monkeypatch, caplog):
    from cflib.crazyflie.toccache import TocCache

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    cache = TocCache(rw_cache=str(cflib_cache_dir()))
    with caplog.at_level(logging.INFO, logger="cflib"):
        cache.insert(0x1234ABCD, {})
    assert not [r for r in caplog.records if "Could not save cache" in r.getMessage()]
    assert (tmp_path / "tornadodrone" / "cflib" / "1234ABCD.json").is_file()


def test_help_rewraps_each_paragraph_to_the_terminal():
    """A docstring's line breaks are its source's, not the terminal's: each paragraph reads as one line when wide."""
    res = CliRunner().invoke(app, ["fly", "--help"], terminal_width=1000, env={"COLUMNS": "1000"})
    assert res.exit_code == 0
    lines = [ln.strip(" │") for ln in res.output.splitlines()]
    assert any(ln.startswith("Prints each flight event") and ln.endswith("run.json records the law.") for ln in lines)
    assert any(ln.startswith("Exit codes: 0 landed on the pad") and ln.endswith("130 interrupted (landed).")
               for ln in lines)  # fmt: skip


def test_a_message_is_one_line_however_long_off_a_terminal(tmp_path):
    """`run folder: PATH` stays one line when piped (rich wraps at 80 columns off a terminal): scripts read it."""
    out = tmp_path / ("a-folder-name-long-enough-to-pass-eighty-columns-" * 2) / "run"
    res = subprocess.run([sys.executable, "-m", "tornadodrone", "-q", "baseline", "--scenario", "spl", "--episodes",
                          "1", "--seed", "1", "--out", str(out)], capture_output=True, text=True, cwd=ROOT,
                         timeout=600, env={**os.environ, "COLUMNS": "80"})  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert f"run folder: {out} (seed 1)" in res.stdout.splitlines(), res.stdout
