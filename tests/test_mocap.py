"""Motion capture through the motioncapture package against a real VRPN server (build/vrpn/vrpn_feeder)."""

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tornadodrone.errors import ExitCode
from tornadodrone.link.dryrun import free_port
from tornadodrone.link.flight import FlightError, fly_profile
from tornadodrone.link.mocap import MocapError, MotionCaptureSource
from tornadodrone.link.vrpn_feeder import FEEDER
from tornadodrone.policy import BUNDLED_POLICY, Agent
from tornadodrone.profiles import load_profile

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


@pytest.fixture
def feeder():
    port = free_port()
    proc = subprocess.Popen([str(FEEDER), str(port)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("ready")
    stop = threading.Event()
    lines: list[str] = []

    def pump():
        while not stop.is_set():
            proc.stdin.write("".join(lines))
            proc.stdin.flush()
            time.sleep(0.01)

    t = threading.Thread(target=pump, daemon=True)
    t.start()
    yield port, lines
    stop.set()
    t.join()
    proc.stdin.write("quit\n")
    proc.stdin.flush()
    proc.wait(timeout=5)


def test_vrpn_poses_and_quaternion_order(feeder):
    port, lines = feeder
    lines += ["cf 0.1 -0.2 0.3 0 0 0.3826834 0.9238795\n", "pad 1.0 2.0 0.5 0.1 0.2 0.3 0.9273618\n"]
    src = MotionCaptureSource("vrpn", f"127.0.0.1:{port}", "cf", "pad", timeout_s=3.0)
    try:
        frame = _next_frame(src)
        np.testing.assert_allclose(frame.drone_pos, [0.1, -0.2, 0.3], atol=1e-6)
        np.testing.assert_allclose(frame.drone_quat, [0, 0, 0.3826834, 0.9238795], atol=1e-6)  # x, y, z, w
        np.testing.assert_allclose(frame.pad_quat, [0.1, 0.2, 0.3, 0.9273618], atol=1e-6)
    finally:
        src.close()


def test_missing_pad_body_is_named(feeder):
    port, lines = feeder
    lines.append("cf 0 0 0 0 0 0 1\n")
    with pytest.raises(MocapError, match=r"vrpn://127\.0\.0\.1:\d+: rigid body 'pad' not in the stream \(seen: cf\)"):
        MotionCaptureSource("vrpn", f"127.0.0.1:{port}", "cf", "pad", timeout_s=1.0)


def test_unreachable_host_fails_at_the_deadline():
    port = free_port()  # nothing listens there
    with pytest.raises(MocapError, match=rf"vrpn://127\.0\.0\.1:{port}: no motion-capture frames within 1\.0 s"):
        MotionCaptureSource("vrpn", f"127.0.0.1:{port}", "cf", "pad", timeout_s=1.0)


def vrpn_profile(faults=None):
    base = load_profile(ROOT / "profiles" / "flight" / "dry-run-vrpn.yaml")
    f = base.flight
    port = free_port()
    emulator = f.emulator.model_copy(update={"faults": f.emulator.faults.model_copy(update=faults or {})})
    mocap = f.mocap.model_copy(update={"host": f"127.0.0.1:{port}"})
    new = f.model_copy(update={"uri": f"udp://127.0.0.1:{free_port()}", "mocap": mocap, "emulator": emulator})
    return base.model_copy(update={"flight": new})


def test_vrpn_dry_run_lands_on_the_moving_pad(tmp_path):
    log = fly_profile(vrpn_profile(), Agent.load(BUNDLED_POLICY), tmp_path)
    assert log.exit_code is ExitCode.OK, log.events
    # rates and latencies are wall-clock figures: benchmarks/bench_mocap.py measures them; here, that they exist
    assert log.setpoint_rate_hz() > 0 and len(log.mocap_latency_s) > 10 and np.isfinite(log.latency_ms()["median"])


def test_vrpn_dropout_holds_then_lands(tmp_path):
    log = fly_profile(vrpn_profile({"mocap_pause_after_s": 3.5}), Agent.load(BUNDLED_POLICY), tmp_path)
    assert log.exit_code is ExitCode.MOCAP_LOST
    whats = [w for _, w in log.events]
    assert any(w.startswith("hold: mocap stale") for w in whats) and whats[-1] == "landed, motors off"


def test_a_frozen_tracker_is_a_dropout_it_holds_then_lands(tmp_path):
    """The VRPN server goes on sending the drone's last pose: repeats are no new frames."""
    log = fly_profile(vrpn_profile({"mocap_freeze_after_s": 3.5}), Agent.load(BUNDLED_POLICY), tmp_path)
    assert log.exit_code is ExitCode.MOCAP_LOST, log.events
    whats = [w for _, w in log.events]
    assert any(w.startswith("hold: mocap stale") for w in whats) and whats[-1] == "landed, motors off"


def test_a_repeated_drone_pose_is_no_new_frame_and_a_moved_one_is(feeder):
    port, lines = feeder
    lines += ["cf 0.1 -0.2 0.3 0 0 0 1\n", "pad 1.0 2.0 0.5 0 0 0 1\n"]
    src = MotionCaptureSource("vrpn", f"127.0.0.1:{port}", "cf", "pad", timeout_s=3.0)
    try:
        first = _next_frame(src)
        lines[1] = "pad 1.1 2.0 0.5 0 0 0 1\n"  # the pad moves on, the drone's pose repeats
        assert src.wait_for(lambda s: s._latest["pad"][0] > first.t_s, 30.0)  # newer pad poses arrived
        assert src.read() is None
        lines[0] = "cf 0.1 -0.2 0.301 0 0 0 1\n"
        moved = _next_frame(src)
        assert moved.drone_pos[2] == pytest.approx(0.301) and moved.pad_pos[0] == pytest.approx(1.1)
    finally:
        src.close()


def _next_frame(src):
    frames = []  # the frame read() returns once a new pose of each body has arrived
    assert src.wait_for(lambda s: frames.append(s.read()) or frames[-1] is not None, 30.0), "no frame within 30 s"
    return frames[-1]


def test_vrpn_stream_without_pad_never_takes_off(tmp_path):
    with pytest.raises(FlightError) as exc:
        fly_profile(vrpn_profile({"mocap_omit_pad": True}), Agent.load(BUNDLED_POLICY), tmp_path)
    assert exc.value.exit_code is ExitCode.MOCAP_LOST and "rigid body 'pad' not in the stream" in str(exc.value)


def test_the_feeder_is_found_outside_a_checkout(tmp_path, monkeypatch):
    """An installed wheel has no build/: $TORNADO_VRPN_FEEDER, then PATH, name the feeder; neither is one line."""
    from tornadodrone.link import vrpn_feeder

    monkeypatch.setattr(vrpn_feeder, "FEEDER", tmp_path / "no-checkout" / "vrpn_feeder")
    monkeypatch.delenv(vrpn_feeder.FEEDER_ENV, raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    with pytest.raises(FileNotFoundError, match="make vrpn.*TORNADO_VRPN_FEEDER"):
        vrpn_feeder.feeder_path()
    (tmp_path / "bin").mkdir()
    on_path = tmp_path / "bin" / "vrpn_feeder"
    on_path.write_bytes(FEEDER.read_bytes())
    on_path.chmod(0o755)
    assert vrpn_feeder.feeder_path() == on_path
    monkeypatch.setenv(vrpn_feeder.FEEDER_ENV, str(tmp_path / "elsewhere"))
    with pytest.raises(FileNotFoundError, match="elsewhere"):
        vrpn_feeder.feeder_path()
    monkeypatch.setenv(vrpn_feeder.FEEDER_ENV, str(on_path))
    assert vrpn_feeder.feeder_path() == on_path


@pytest.mark.parametrize("kind, host", [("vicon", "127.0.0.1:1"), ("optitrack", "127.0.0.1")])
def test_a_backend_whose_connect_would_freeze_the_process_fails_at_the_deadline(kind, host):
    """libmotioncapture's vicon backend retries Connect forever holding the GIL: a child process probes first."""
    code = ("import sys\nfrom tornadodrone.link.mocap import MocapError, MotionCaptureSource\n"
            "try:\n    MotionCaptureSource(sys.argv[1], sys.argv[2], 'cf', 'pad', timeout_s=1.0)\n"
            "except MocapError as exc:\n    print(exc)\n")  # fmt: skip
    res = subprocess.run([sys.executable, "-c", code, kind, host], capture_output=True, text=True, timeout=120,
                         cwd=ROOT)  # fmt: skip
    assert res.stdout.strip() == f"{kind}://{host}: no {kind} server answered within 1.0 s", res.stdout + res.stderr
