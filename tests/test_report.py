"""`tornado report` on run folders made here: tables match the per-episode data, figures are real PNGs."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.metrics import wilson_interval
from tornadodrone.evaluation.suite import run_suite
from tornadodrone.policy.actor import random_actor
from tornadodrone.policy.agent import Agent, training_meta
from tornadodrone.policy.train import train
from tornadodrone.profiles import Profile, load_profile, parse_profile, resolve_scenarios

SCEN = ["spl", "lmpl-wd-8500"]
# One worker makes the run folders, once; they take seconds, so the inner loop leaves them out.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("report-runs")]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    profiles = [load_profile(p) for s in SCEN for p in resolve_scenarios(s)]
    run_suite(profiles, lambda prof: (lambda n, dt: EkfPidBaseline(n, dt, prof.baseline)), "baseline",
              root / "baseline", episodes=8, seed=2)  # fmt: skip
    agent = Agent.from_actor(random_actor(seed=1, meta=training_meta(Profile())))
    run_suite([agent.fit(p) for p in profiles], lambda prof: (lambda n, dt: agent), "eval", root / "agent",
              episodes=8, seed=2)  # fmt: skip
    tiny = parse_profile({"env": {"episode_s": 2.0}, "train": {"n_envs": 8, "net_arch": [16], "learning_starts": 200,
                          "gradient_steps": 1, "eval_episodes": 4, "eval_scenarios": ["spl"]}})  # fmt: skip
    train(tiny, root / "train", steps=800)
    return root


@pytest.fixture(scope="module")
def report_dir(runs, tmp_path_factory):
    """`tornado report` of the agent, baseline and training runs, built once: the tests below only read it."""
    out = tmp_path_factory.mktemp("report") / "rep"
    res = CliRunner().invoke(app, ["report", str(runs / "agent"), str(runs / "baseline"), str(runs / "train"),
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    return out


def test_tables_have_the_rows_and_match_episode_data(runs, report_dir):
    out = report_dir
    res = pd.read_csv(out / "results.csv")
    assert list(res.columns) == ["run", "scenario", "metric", "value", "ci_low", "ci_high"]
    assert {"value", "ci_low", "ci_high"} <= set(res.select_dtypes("number").columns)  # numbers, not strings
    assert list(dict.fromkeys(res["scenario"])) == ["SPL", "LMPL-WD-8500"]

    def value(run_prefix, scenario, metric, col="value"):
        rows = res[res["run"].str.startswith(run_prefix) & (res["scenario"] == scenario) & (res["metric"] == metric)]
        assert len(rows) == 1, (run_prefix, scenario, metric)
        return rows[col].item()

    ep = pd.read_csv(runs / "baseline" / "lmpl-wd-8500" / "episodes.csv")
    k, n = int((ep["outcome"] == "success").sum()), len(ep)
    assert value("baseline: ekf-pid", "LMPL-WD-8500", "success_rate") == pytest.approx(k / n)
    lo, hi = wilson_interval(k, n)
    assert value("baseline: ekf-pid", "LMPL-WD-8500", "success_rate", "ci_low") == pytest.approx(lo)
    assert value("baseline: ekf-pid", "LMPL-WD-8500", "success_rate", "ci_high") == pytest.approx(hi)
    assert value("paper EKF+PID", "SPL", "success_rate") == pytest.approx(0.8)
    spl = pd.read_csv(runs / "baseline" / "spl" / "episodes.csv")
    offsets = spl.loc[spl["outcome"] == "success", "touchdown_offset_cm"]
    assert value("baseline: ekf-pid", "SPL", "precision_mean_cm") == pytest.approx(offsets.mean())
    assert value("baseline: ekf-pid", "SPL", "precision_mean_cm", "ci_low") < offsets.mean()
    assert {"wind_recognition_x_wind", "velocity_correlation_median"} <= set(res["metric"])
    t1 = (out / "table1_success.md").read_text()
    assert "LMPL-WD-8500" in t1 and "paper EKF+PID %" in t1
    assert "LMPL-WD-8500" in (out / "table3_precision_wind.md").read_text()
    assert "paper agent (real flight)" in (out / "table4_velocity_correlation.md").read_text()
    assert "x_no_wind" in (out / "table5_wind_recognition.md").read_text()
    report = (out / "report.md").read_text()
    assert "Table I" in report and "real-flight" in report and "agent" in report and "ekf-pid" in report
    assert "results.csv" in report


def test_report_embeds_one_short_animation_per_scenario_with_every_run_side_by_side(report_dir):
    out = report_dir
    report = (out / "report.md").read_text()
    gifs = sorted((out / "animations").glob("*.gif"))
    assert [g.name for g in gifs] == ["lmpl-wd-8500.gif", "spl.gif"]
    for gif in gifs:
        line = next(ln for ln in report.splitlines() if f"animations/{gif.name}" in ln)
        assert "agent" in line and "baseline: ekf-pid" in line  # both runs, on the same episode seed
        with Image.open(gif) as im:
            assert 2 <= im.n_frames <= 13 and im.size == (2 * 360, 360)  # one 360 px panel per run


def test_report_overlays_every_runs_offsets(report_dir):
    out = report_dir
    assert "figures/offsets.png" in (out / "report.md").read_text()
    with Image.open(out / "figures" / "offsets.png") as im:
        assert im.size[0] > 400 and im.size[1] > 200


def test_replay_writes_a_gif_of_the_episode(runs, tmp_path):
    out = tmp_path / "ep.gif"
    res = CliRunner().invoke(app, ["replay", str(runs / "agent"), "--scenario", "lmpl-wd-8500", "--episode", "3",
                                   "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    ep = pd.read_csv(runs / "agent" / "lmpl-wd-8500" / "episodes.csv").iloc[3]
    with Image.open(out) as im:
        n = im.n_frames
        frames = []
        for k in (0, n - 1):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
    assert im.size == (480, 480)
    duration_s = ep["time_to_land_s"] if ep["outcome"] == "success" else None
    if duration_s:
        assert n == pytest.approx(duration_s * 10, abs=3)  # 10 frames per simulated second
    assert not np.array_equal(frames[0], frames[-1])
    red = (frames[0][..., 0] > 180) & (frames[0][..., 1] < 90) & (frames[0][..., 2] < 90)
    blue = (frames[0][..., 2] > 150) & (frames[0][..., 0] < 80)
    assert red.sum() > 30 and blue.sum() > 10  # the pad (red) and the drone (blue) are drawn


def test_replay_writes_an_mp4_when_imageio_ffmpeg_is_there(runs, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from tornadodrone.report.replay import replay

    path = replay(runs / "agent", "spl", 0, tmp_path / "ep.mp4", max_frames=6)
    assert path.read_bytes()[4:8] == b"ftyp"  # an MP4 container


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_an_animation_that_cannot_be_written_whole_leaves_the_earlier_one(tmp_path, suffix):
    """A file-size limit (or a full disk) mid-write: the error names the file, and no cut file replaces the old
    one (ffmpeg says nothing to us when its last write fails, so an MP4 is read back before it counts)."""
    import subprocess
    import sys

    old = tmp_path / f"ep{suffix}"
    old.write_bytes(b"the earlier animation")
    code = ("import numpy as np, sys; from pathlib import Path; from tornadodrone.report.replay import _write_images\n"
            "images = list(np.random.default_rng(0).integers(0, 255, (30, 256, 256, 3), dtype=np.uint8))\n"
            "try:\n    _write_images(images, Path(sys.argv[1]), 10.0)\n"
            "except OSError as exc:\n    print(exc.filename, exc.strerror); sys.exit(74)\n")

    def limit() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (64_000, 64_000))  # 30 frames of noise take megabytes

    res = subprocess.run([sys.executable, "-c", code, str(old)], capture_output=True, text=True, preexec_fn=limit,
                         timeout=300, check=False)  # fmt: skip
    assert res.returncode == 74 and res.stdout.startswith(str(old)), (res.stdout, res.stderr[-2000:])
    assert old.read_bytes() == b"the earlier animation" and [p.name for p in tmp_path.iterdir()] == [old.name]


@pytest.mark.parametrize(
    "args, named",
    [
        (["--scenario", "ctl"], "no scenario 'ctl'"),
        (["--scenario", "spl", "--episode", "99"], "episode 99 out of range"),
        (["--scenario", "spl", "--out", "x.avi"], "write a .gif or an .mp4"),
    ],
)
def test_replay_bad_input_is_one_line(runs, tmp_path, args, named):
    res = CliRunner().invoke(app, ["replay", str(runs / "agent"), *args])
    assert res.exit_code == 2 and named in res.output and "Traceback" not in res.output


def test_training_figure_of_a_run_without_finished_episodes_says_why(tmp_path):
    from tornadodrone.report.figures import training_figure
    from tornadodrone.report.runs import TrainRun

    progress = pd.DataFrame({"steps": [100, 200], "mean_reward": [np.nan, np.nan], "mean_length": [np.nan, np.nan]})
    path = training_figure(TrainRun(tmp_path, progress, None), tmp_path / "t.png")
    gray = np.asarray(Image.open(path).convert("L"))
    h, w = gray.shape
    top_axes_middle = gray[int(0.2 * h):int(0.35 * h), int(0.25 * w):int(0.75 * w)]
    assert (top_axes_middle < 150).sum() > 200  # the note's text, where empty axes would be white


def test_every_figure_is_a_real_nonblank_png(report_dir):
    out = report_dir
    report = (out / "report.md").read_text()
    pngs = sorted((out / "figures").glob("*.png"))
    names = {p.name for p in pngs}
    for needed in ("reward.png", "training_train.png", "wind_recognition_agent.png",
                   "trajectory_agent_spl.png", "velocity_baseline_lmpl-wd-8500.png"):  # fmt: skip
        assert needed in names
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = np.asarray(Image.open(p).convert("L"), dtype=float)
        assert img.std() > 5.0, p.name  # not blank
        assert f"figures/{p.name}" in report


@pytest.mark.parametrize(
    "damage, named",
    [
        (lambda d: (d / "spl" / "episodes.csv").unlink(), "spl/episodes.csv"),
        (lambda d: (d / "spl" / "summary.json").write_text("{not json"), "spl/summary.json"),
        (lambda d: (d / "run.json").write_text("[]"), "run.json"),
        (lambda d: pd.read_csv(d / "spl" / "episodes.csv").drop(columns=["outcome"])
         .to_csv(d / "spl" / "episodes.csv", index=False), "spl/episodes.csv"),  # fmt: skip
        (lambda d: (d / "spl" / "traces.npz").write_bytes(b"PK\x03\x04broken"), "spl/traces.npz"),
    ],
)
def test_broken_run_folder_is_one_line_error(runs, tmp_path, damage, named):
    broken = tmp_path / "broken"
    shutil.copytree(runs / "baseline", broken)
    damage(broken)
    res = CliRunner().invoke(app, ["report", str(broken), "--out", str(tmp_path / "rep")])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and named in lines[0] and "Traceback" not in res.output


def test_run_json_lists_the_scenarios(runs):
    assert json.loads((runs / "agent" / "run.json").read_text())["scenarios"] == ["SPL", "LMPL-WD-8500"]


def test_runs_sharing_a_folder_name_stay_apart_and_a_run_given_twice_is_refused(runs, tmp_path):
    import shutil

    agent = runs / "agent"
    a, b = tmp_path / "a" / "agent", tmp_path / "b" / "agent"
    shutil.copytree(agent, a)
    shutil.copytree(agent, b)
    res = CliRunner().invoke(app, ["report", str(a), str(b), "--out", str(tmp_path / "rep")])
    assert res.exit_code == 0, res.output
    md = (tmp_path / "rep" / "table1_success.md").read_text()
    assert "| a/agent: agent success %" in md and "| b/agent: agent success %" in md
    twice = CliRunner().invoke(app, ["report", str(a), str(a), "--out", str(tmp_path / "rep2")])
    assert twice.exit_code == 2 and "given twice" in twice.output


def test_a_table_with_nothing_to_show_says_so_and_a_still_pad_has_no_correlation_row(tmp_path):
    spl = load_profile(resolve_scenarios("spl")[0])
    run_suite([spl], lambda prof: (lambda n, dt: EkfPidBaseline(n, dt, prof.baseline)), "baseline", tmp_path / "run",
              episodes=2, seed=2)  # fmt: skip
    out = tmp_path / "calm"
    res = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "table3_precision_wind.md").read_text().endswith("No scenario of these runs belongs in this table.\n")
    table4 = (out / "table4_velocity_correlation.md").read_text()
    assert "ekf-pid" not in table4 and "paper agent (real flight)" in table4  # our still pad: nothing to correlate
    assert "|" in (out / "table1_success.md").read_text()
