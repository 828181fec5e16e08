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
    from tornadodrone.sweep.cluster import shutdown
    from tornadodrone.sweep.shard import run_suite_sharded

    profiles = [short("spl"), short("lmpl-wd-8500")]
    factory = lambda p: (lambda n, dt: EkfPidBaseline(n, dt, p.baseline))  # noqa: E731
    run_suite(profiles, factory, "baseline", tmp_path / "one", 6, 2)
    try:
        run_suite_sharded(profiles, factory, "baseline", tmp_path / "many", 2, 6, 2)
    finally:
        shutdown()
    for p in ("spl", "lmpl-wd-8500"):
        for name in ("episodes.csv", "summary.json"):
            assert (tmp_path / "one" / p / name).read_bytes() == (tmp_path / "many" / p / name).read_bytes()


def test_workers_with_pybullet_is_refused_in_one_line():
    proc = tornado("baseline", "--scenario", "spl", "--episodes", "2", "--physics", "pybullet", "--workers", "2")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "--workers" in proc.stderr
