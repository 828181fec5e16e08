"""Sharded evaluation (`--workers N` on Ray) writes the run folder a single process writes."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import RAY_DEADLINE_S

from tornadodrone.ekf import EkfPidBaseline
from tornadodrone.evaluation.runner import run_scenario
from tornadodrone.evaluation.suite import run_suite
from tornadodrone.policy import BUNDLED_POLICY, Agent
from tornadodrone.profiles import load_profile, parse_profile, resolve_scenarios
from tornadodrone.sweep.shard import merge_shards, plan_shards, run_shard

pytest.importorskip("ray")
pytestmark = pytest.mark.xdist_group("ray")  # one local Ray cluster at a time under `make test`

ROOT = Path(__file__).resolve().parents[1]


def short(name: str, episode_s: float = 6.0, trace_every: int = 3):
    data = load_profile(resolve_scenarios(name)[0]).model_dump(mode="json")
    data["env"]["episode_s"] = episode_s
    data["evaluation"]["trace_every"] = trace_every
    return parse_profile(data, name)


def test_plan_covers_every_episode_once():
    shards = plan_shards([10, 3, 1], 4)
    for index, n in enumerate([10, 3, 1]):
        mine = [s for s in shards if s.index == index]
        assert len(mine) == min(4, n)
        covered = [k for s in mine for k in range(s.start, s.stop)]
        assert covered == list(range(n))


@pytest.mark.parametrize("controller", ["agent", "baseline"])
def test_shards_merge_to_the_single_process_files(tmp_path, controller):
    prof = short("spl-wd-4500")
    if controller == "agent":
        agent = Agent.load(BUNDLED_POLICY)
        prof = agent.fit(prof)
        make = lambda n, dt: agent  # noqa: E731 - one agent for every batch, as `tornado eval` does
    else:
        make = lambda n, dt: EkfPidBaseline(n, dt, prof.baseline)  # noqa: E731
    single = run_scenario(prof, make, 11, 7, tmp_path / "one")
    parts = [run_shard(prof, make, s, 11, 7) for s in plan_shards([11], 3)]
    merged = merge_shards(prof, parts[::-1], 7, tmp_path / "many", 0.0)  # shards may finish in any order
    for name in ("episodes.csv", "summary.json", "profile.yaml"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "many" / name).read_bytes(), name
    assert merged.summary == single.summary
    with np.load(tmp_path / "one" / "traces.npz") as a, np.load(tmp_path / "many" / "traces.npz") as b:
        assert np.array_equal(a["active"], b["active"]) and np.array_equal(a["t_s"], b["t_s"])
        on = a["active"]
        for field in ("drone_pos", "pad_pos", "target", "wind_force"):
            assert np.array_equal(a[field][on], b[field][on]), field


def tornado(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_ADDRESS": ""}
    return subprocess.run([sys.executable, "-m", "tornadodrone.cli", *args], env=env, capture_output=True,
                          text=True, timeout=RAY_DEADLINE_S)  # fmt: skip


@pytest.mark.slow
def test_eval_with_workers_equals_single_process_on_episodes_csv(tmp_path):
    args = ("eval", "--scenario", "spl-wd-4500", "--episodes", "9", "--seed", "11")
    one = tornado(*args, "--out", str(tmp_path / "one"))
    many = tornado(*args, "--workers", "2", "--out", str(tmp_path / "many"))
    assert one.returncode == 0, one.stderr[-2000:]
    assert many.returncode == 0, many.stderr[-2000:]
    for name in ("episodes.csv", "summary.json"):
        a = (tmp_path / "one" / "spl-wd-4500" / name).read_bytes()
        assert a == (tmp_path / "many" / "spl-wd-4500" / name).read_bytes(), name


@pytest.mark.slow
def test_baseline_suite_sharded_on_ray_equals_run_suite(tmp_path):
    import ray

    from tornadodrone.sweep.cluster import shutdown
    from tornadodrone.sweep.shard import run_suite_sharded

    profiles = [short("spl"), short("lmpl-wd-8500")]
    factory = lambda p: (lambda n, dt: EkfPidBaseline(n, dt, p.baseline))  # noqa: E731
    run_suite(profiles, factory, "baseline", tmp_path / "one", 6, 2)
    try:
        run_suite_sharded(profiles, factory, "baseline", tmp_path / "many", 2, 6, 2)
        # The local Ray's workers run at this process's niceness, not Ray's default of 15, which starves
        # them whenever anything else wants the cores.
        assert ray.get(ray.remote(lambda: os.nice(0)).remote()) == os.nice(0)
    finally:
        shutdown()
    for p in ("spl", "lmpl-wd-8500"):
        for name in ("episodes.csv", "summary.json"):
            assert (tmp_path / "one" / p / name).read_bytes() == (tmp_path / "many" / p / name).read_bytes()


def test_workers_with_pybullet_is_refused_in_one_line():
    proc = tornado("baseline", "--scenario", "spl", "--episodes", "2", "--physics", "pybullet", "--workers", "2")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "--workers" in proc.stderr


def _tagged(tag: str) -> dict[int, tuple[int, str]]:
    """``{pid: (start time, command line)}`` of the processes whose environment holds ``TEST_TAG=tag``."""
    from tornadodrone.sweep.reaper import PROC, processes_with_env

    found = {}
    for pid, started in processes_with_env("TEST_TAG", tag).items():
        try:
            cmdline = (PROC / str(pid) / "cmdline").read_bytes()
        except OSError:  # gone since
            continue
        found[pid] = started, cmdline.replace(b"\0", b" ").decode(errors="replace")
    return found


def _wait_for(condition, what: str, deadline_s: float = RAY_DEADLINE_S):
    """Poll ``condition()`` until it is truthy (a state to reach, not a time to wait); fail after the deadline."""
    import time

    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        if value := condition():
            return value
        time.sleep(0.2)
    pytest.fail(f"never: {what}")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="the reaper finds Ray's processes in /proc")
@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM"])
def test_ray_processes_end_with_a_killed_workers_command(tmp_path, how):
    import signal

    tag = f"{os.getpid()}-{how}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_ADDRESS": "", "TEST_TAG": tag}
    args = ["baseline", "--scenario", "spl", "--episodes", "10000", "--workers", "2", "--out", str(tmp_path / "run")]
    proc = subprocess.Popen([sys.executable, "-m", "tornadodrone.cli", *args], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)  # fmt: skip
    try:

        def shard_running() -> bool:
            assert proc.poll() is None, proc.stderr.read()[-2000:]  # it ended before any shard ran
            return any("run_shard" in c for _, c in _tagged(tag).values())

        _wait_for(shard_running, "Ray ran a shard")
        tagged = _tagged(tag)
        (reaper,) = [pid for pid, (_, c) in tagged.items() if "tornadodrone.sweep.reaper" in c]
        ray_pids = set(tagged) - {proc.pid, reaper}
        assert len(ray_pids) >= 4  # GCS server, raylet, agents, the two workers
        os.kill(proc.pid, getattr(signal, how))  # the command alone, not its process group
        _, stderr = proc.communicate(timeout=RAY_DEADLINE_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    if how == "SIGTERM":
        lines = [ln for ln in stderr.splitlines() if ln.startswith("error:")]
        assert proc.returncode == 130 and lines == ["error: tornado baseline: interrupted"], stderr[-2000:]
        assert "SIGTERM received" not in stderr  # not Ray's native stack dump
    from tornadodrone.sweep.reaper import alive

    _wait_for(lambda: not alive(reaper, tagged[reaper][0]), "the reaper finished")
    # Once the reaper is done, nothing of the command's Ray is left (on its own, Ray's agents outlive a
    # killed driver by about a minute).
    assert not set(_tagged(tag)) & ray_pids
