"""Bitcraze's own example programs, from cflib's sdist, flown unmodified (only the URI) against the emulator.

``tools/fetch_cflib_examples.sh`` unpacks them into build/cflib/src/examples (``make test`` runs
it). Each program runs as a subprocess with ``CFLIB_URI`` set (they read it through
``uri_helper.uri_from_env``), under a timeout, and must do what it says, judged by its output
and by the emulator's own state and trace.

``step-by-step/sbs_swarm.py`` hard-codes four radio URIs in a list: the test replaces those
four strings (the URI, nothing else) with four emulators' URIs.

Not run, with the reason:

- lighthouse/upload_geos.py leaves the link as soon as it has queued its writes (no callback, no
  wait), so nothing reaches the drone, emulated or real; the same writes through cflib's
  LighthouseConfigWriter are flown in test_emulator_memory.py.
- lighthouse/multi_bs_geometry_estimation.py needs lighthouse sweep angles, not emulated.
"""

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tornadodrone.link import firmware_toc as toc
from tornadodrone.link.emulate import emulator_env, load_emulate_config
from tornadodrone.link.emulator import CrazyflieEmulator
from tornadodrone.profiles import resolve_profile

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "build" / "cflib" / "src" / "examples"
CFG = load_emulate_config(resolve_profile("emulator", "flight"), {})  # `tornado emulate`'s own defaults
START = CFG.drone_start_m
pytestmark = [pytest.mark.slow, pytest.mark.skipif(not EXAMPLES.is_dir(),
                                                   reason="run tools/fetch_cflib_examples.sh (make test does)")]


def _env():
    """The world `tornado emulate` flies by default: its pad a 2 cm tile at rest, so the floor is clear."""
    return emulator_env(CFG)


@pytest.fixture
def emu():
    with CrazyflieEmulator(_env(), port=0, drone_start_m=START, seed=CFG.seed, decks=CFG.decks, trace=True) as e:
        yield e


def run(example: str, uri: str, cwd: Path, timeout_s: float = 150, args: tuple[str, ...] = ()) -> str:
    env = {**os.environ, "CFLIB_URI": uri}
    proc = subprocess.run([sys.executable, str(EXAMPLES / example), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout_s)  # fmt: skip
    assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-3000:])
    return proc.stdout


def trace(emu) -> tuple[np.ndarray, np.ndarray]:
    rows = list(emu.trace)
    return np.array([p for _, p, _ in rows]), np.array([m for _, _, m in rows])


def values(out: str, name: str) -> list[float]:
    return [float(v) for v in re.findall(rf"'?{re.escape(name)}'?: ([-0-9.e+]+)", out)]


def param(emu, group, name):
    return emu.params[toc.param_index(group, name)]


def test_basiclog_logs_plausible_state_and_fp16_battery(emu, tmp_path):
    out = run("logging/basiclog.py", emu.uri, tmp_path)
    vbat = values(out, "pm.vbat")
    assert len(vbat) > 10 and all(3.0 < v < 4.3 for v in vbat)  # FP16 decoded right
    assert all(abs(x - START[0]) < 0.01 for x in values(out, "stateEstimate.x"))
    assert all(abs(r) < 1.0 for r in values(out, "stabilizer.roll"))


def test_basiclog_sync_streams_the_stabilizer_block(emu, tmp_path):
    out = run("logging/basiclog_sync.py", emu.uri, tmp_path)
    assert len(values(out, "stabilizer.yaw")) > 300  # 10 s at 100 Hz, allowing for a busy machine


def test_basicparam_reads_every_param_and_writes_one(emu, tmp_path):
    out = run("parameters/basicparam.py", emu.uri, tmp_path)
    assert "Have fetched all parameter values." in out
    assert "Read back: pid_attitude.pitch_kd=0.1234" in out
    assert "1024kb of flash" in out
    assert math.isclose(param(emu, "pid_attitude", "pitch_kd"), 0.1234, rel_tol=1e-6)


def test_persistent_params_store_and_clear(emu, tmp_path):
    out = run("parameters/persistent_params.py", emu.uri, tmp_path)
    assert "Persisted ring.effect!" in out and "Cleared ring.effect!" in out
    assert "PersistentParamState(is_stored=True, default_value=6, stored_value=10)" in out
    assert param(emu, "ring", "effect") == 10 and toc.param_index("ring", "effect") not in emu.stored


def test_persistent_params_from_file(emu, tmp_path):
    run("parameters/persistent_params_from_file.py", emu.uri, tmp_path)
    idx = toc.param_index("activeMarker", "back")
    assert emu.stored[idx] == 30 and emu.params[idx] == 30


def test_sbs_connect_log_param_sets_the_estimator(emu, tmp_path):
    out = run("step-by-step/sbs_connect_log_param.py", emu.uri, tmp_path)
    assert "stabilizer.estimator set at number: 2" in out and "stabilizer.estimator set at number: 1" in out
    assert param(emu, "stabilizer", "estimator") == 1


def test_sbs_motion_commander_takes_off_and_lands(emu, tmp_path):
    out = run("step-by-step/sbs_motion_commander.py", emu.uri, tmp_path)
    assert "Deck is attached!" in out
    pos, motors = trace(emu)
    assert pos[:, 2].max() > 0.4  # DEFAULT_HEIGHT 0.5
    assert pos[-1, 2] < 0.1 and not motors[-1]


def test_motion_commander_demo_flies_its_moves(emu, tmp_path):
    run("autonomy/motion_commander_demo.py", emu.uri, tmp_path)
    pos, motors = trace(emu)
    assert pos[:, 0].max() - START[0] > 0.6  # forward(0.8)
    assert pos[:, 2].max() > 0.65  # take-off 0.3 + up(0.5)
    assert pos[:, 1].min() - START[1] < -0.35  # right(0.5)
    assert pos[-1, 2] < 0.1 and not motors[-1]


def test_autonomous_sequence_reaches_every_waypoint(emu, tmp_path):
    out = run("autonomy/autonomous_sequence.py", emu.uri, tmp_path, timeout_s=200)
    assert "pos: (" in out  # kalman.stateX/Y/Z logged
    pos, _ = trace(emu)
    for wp in [(0, 0, 1.2), (0.5, -0.5, 1.2), (0.5, 0.5, 1.2), (-0.5, 0.5, 1.2), (-0.5, -0.5, 1.2), (0, 0, 0.4)]:
        assert np.linalg.norm(pos - wp, axis=1).min() < 0.1, wp


def test_autonomous_sequence_high_level_flies_the_figure8(emu, tmp_path):
    out = run("autonomy/autonomous_sequence_high_level.py", emu.uri, tmp_path)
    assert "The sequence is" in out and 1 in emu.trajectories
    pos, motors = trace(emu)
    flying = pos[motors]
    assert flying[:, 2].max() > 0.9  # take-off to 1.0 m
    assert np.ptp(flying[:, 0]) > 1.0 and np.ptp(flying[:, 1]) > 0.4  # the figure 8 relative to the take-off point
    assert pos[-1, 2] < 0.1 and not motors[-1]


def test_sbs_swarm_flies_four_drones_through_their_sequences(tmp_path):
    text = (EXAMPLES / "step-by-step" / "sbs_swarm.py").read_text()
    radio = [f"radio://0/20/2M/E7E7E7E70{k}" for k in range(1, 5)]
    starts = [(-1.5, -1.5), (1.5, -1.5), (-1.5, 1.5), (1.5, 1.5)]
    emus = [CrazyflieEmulator(_env(), port=0, drone_start_m=s, trace=True).start() for s in starts]
    try:
        for r, e in zip(radio, emus, strict=True):
            assert r in text
            text = text.replace(r, e.uri)
        (tmp_path / "sbs_swarm.py").write_text(text)
        proc = subprocess.run([sys.executable, str(tmp_path / "sbs_swarm.py")], cwd=tmp_path, capture_output=True,
                              text=True, timeout=150)  # fmt: skip
        assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-3000:])
        # the example's relative go_to legs, per drone, from its take-off point (x0 = y0 = +0.5, x1 = y1 = -0.5)
        legs = [[(-0.5, 0.5), (0.5, -0.5), (0.5, 0.0)], [(0.5, 0.5), (-0.5, -0.5), (0.0, -0.5)],
                [(0.5, -0.5), (-0.5, 0.5), (-0.5, 0.0)], [(-0.5, -0.5), (0.5, 0.5), (0.0, 0.5)]]  # fmt: skip
        for e, start, moves in zip(emus, starts, legs, strict=True):
            pos, motors = trace(e)
            assert pos[:, 2].max() > 0.9 and pos[-1, 2] < 0.1 and not motors[-1]
            point = np.array([*start, 1.0])
            for dx, dy in moves:
                point = point + [dx, dy, 0.0]
                assert np.linalg.norm(pos - point, axis=1).min() < 0.1, (start, point)
            assert param(e, "led", "bitmask") == 0
    finally:
        for e in emus:
            e.stop()
