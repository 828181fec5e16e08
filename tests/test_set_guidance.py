"""scripts/set_guidance.py: a residual actor's guidance law changed after training, and said so in its card."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml
from conftest import V1_POLICY

from tornadodrone.policy import BUNDLED_POLICY, Agent

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "set_guidance.py"


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, check=False)


def test_new_guidance_same_network_and_the_card_records_the_change(tmp_path):
    out = tmp_path / "fast.safetensors"
    res = run(str(BUNDLED_POLICY), str(out), "descend_radius_m=0.3", "descend_radius_speed_above_mps=0.6")
    assert res.returncode == 0, res.stderr
    before, after = Agent.load(BUNDLED_POLICY), Agent.load(out)
    assert (after.guidance.descend_radius_m, after.guidance.descend_radius_speed_above_mps) == (0.3, 0.6)
    assert after.guidance.lookahead_s == before.guidance.lookahead_s  # untouched fields kept
    obs = np.random.default_rng(0).uniform(-1, 1, (16, 15)).astype(np.float32)
    np.testing.assert_array_equal(after.act(obs), before.act(obs))
    change = after.actor.card["guidance_changes"][-1]
    trained = yaml.safe_load(before.actor.meta["profile"])["env"]["guidance"]["descend_radius_m"]
    assert change["descend_radius_m"] == {"was": before.guidance.descend_radius_m, "now": 0.3, "trained_with": trained}
    assert trained != before.guidance.descend_radius_m  # the bundled law was tuned after training: both recorded
    assert after.actor.meta["profile"] == before.actor.meta["profile"]  # the profile that trained it


def test_refuses_an_offset_actor_an_unknown_field_and_a_bad_value(tmp_path):
    out = tmp_path / "x.safetensors"
    for args, word in [((str(V1_POLICY), str(out), "descend_radius_m=0.3"), "offset mode"),
                       ((str(BUNDLED_POLICY), str(out), "radius=0.3"), "not a guidance field"),
                       ((str(BUNDLED_POLICY), str(out), "descend_radius_m=-1"), "greater than 0"),
                       ((str(BUNDLED_POLICY), str(out), "descend_radius_m=wide"), "not a number")]:  # fmt: skip
        res = run(*args)
        assert res.returncode == 2 and word in res.stderr and len(res.stderr.strip().splitlines()) == 1
        assert not out.exists()
