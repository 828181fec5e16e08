"""``tornado emulate`` as a process: ready line, status lines, Ctrl-C, bad input."""

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from tornadodrone.link import crtp
from tornadodrone.link.dryrun import free_port
from tornadodrone.link.emulate import READY_PREFIX
from tornadodrone.link.vrpn_feeder import FEEDER

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def _start(*args, scenario=("--scenario", "spl")):
    cmd = [sys.executable, "-m", "tornadodrone.cli", "emulate", "--port", "0", *scenario, *args]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _ready(proc, line_out: list | None = None) -> str:
    for line in proc.stdout:
        if line.startswith(READY_PREFIX):
            if line_out is not None:
                line_out.append(line)
            return line[len(READY_PREFIX) :].split()[0]
    raise AssertionError(f"no ready line: {proc.stderr.read()[-2000:]}")


def test_emulate_serves_reports_its_client_and_stops_on_ctrl_c():
    proc = _start()
    try:
        uri = _ready(proc)
        host, port = uri.removeprefix("udp://").split(":")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(5)
        sock.sendto(b"", (host, int(port)))  # an empty datagram first: garbage, counted, harmless
        sock.sendto(crtp.encode(crtp.LINKCTRL, crtp.LINK_ECHO, b"hi"), (host, int(port)))
        while crtp.parse(sock.recv(64)).data != b"hi":
            pass
        client = f"client 127.0.0.1:{sock.getsockname()[1]}"
        for line in proc.stdout:  # plain status lines (stdout is not a terminal)
            if line.startswith(client):
                assert "| armed |" in line and "| garbage 1 |" in line and "packets 1" in line
                break
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
        assert proc.returncode == 0 and "stopped:" in out
    finally:
        proc.kill()


@pytest.mark.skipif(not FEEDER.is_file(), reason="VRPN feeder not built (make vrpn)")
def test_emulate_with_vrpn_publishes_drone_and_pad(tmp_path):
    from tornadodrone.link.mocap import MotionCaptureSource

    vrpn_port = free_port()  # VRPN serves UDP and TCP on it: a TCP-free port can be another test's UDP port
    prof = tmp_path / "emu.yaml"
    prof.write_text(f"name: t\nemulate: {{drone_start_m: [0.3, -0.2], vrpn: {{port: {vrpn_port}}}}}\n")
    proc = _start("--vrpn", "--profile", str(prof))
    try:
        _ready(proc)
        src = MotionCaptureSource("vrpn", f"127.0.0.1:{vrpn_port}", "cf", "pad", timeout_s=10)
        try:
            frame = src.read()  # the source returned once both bodies had a pose
            assert frame is not None and abs(frame.drone_pos[0] - 0.3) < 0.02 and abs(frame.drone_pos[1] + 0.2) < 0.02
        finally:
            src.close()
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=10)
        assert proc.returncode == 0
    finally:
        proc.kill()


@pytest.mark.parametrize("args, what", [(["--controller", "pid9"], "--controller pid9"),
                                        (["--scenario", "nope"], "nope: no such scenario"),
                                        (["--deck", "bcColorLED"], "deck 'bcColorLED': known decks are")])  # fmt: skip
def test_emulate_bad_input_is_one_line_and_exit_2(args, what):
    cmd = [sys.executable, "-m", "tornadodrone.cli", "emulate", *args]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and what in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_emulate_deck_adds_a_deck_to_the_profiles():
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    proc = _start("--deck", "bcColorLedBot", "--deck", "bcLedRing")  # bcLedRing is the profile's already
    try:
        ready: list[str] = []
        uri = _ready(proc, ready)
        assert "decks bcFlow2, bcMultiranger, bcLedRing, bcColorLedTop, bcLighthouse4, bcColorLedBot;" in ready[0]
        cflib.crtp.init_drivers()
        with SyncCrazyflie(uri, cf=Crazyflie()) as scf:
            present = [scf.cf.param.get_value(f"deck.{d}") for d in ("bcFlow2", "bcColorLedBot", "bcLedRing", "bcAI")]
        assert present == ["1", "1", "1", "0"]
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=10)
        assert proc.returncode == 0
    finally:
        proc.kill()


@pytest.mark.parametrize("args, world", [((), "scenario lmpl without its pad"),  # the default: a clear floor
                                         (("--scenario", "spl"), "scenario spl,"),  # a scenario's world: its pad
                                         (("--scenario", "spl", "--no-pad"), "scenario spl without its pad"),
                                         (("--pad",), "scenario lmpl,")])  # fmt: skip
def test_emulate_says_which_world_it_flies(args, world):
    proc = _start(*args, scenario=())
    try:
        ready: list[str] = []
        _ready(proc, ready)
        assert world in ready[0] and ", seed 0," in ready[0]  # the profile's seed (the world's mixes in the port)
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=10)
    finally:
        proc.kill()


def test_a_hang_up_stops_the_emulator_as_ctrl_c_does():
    """The terminal or ssh session gone (SIGHUP): the emulator stops cleanly, exit 0, its last status said."""
    proc = _start()
    try:
        _ready(proc)
        proc.send_signal(signal.SIGHUP)
        out, _ = proc.communicate(timeout=10)
        assert proc.returncode == 0 and "stopped:" in out
    finally:
        proc.kill()


def test_emulate_keeps_serving_when_its_output_pipe_closes():
    """`tornado emulate | head -1`: the reader leaves after the ready line; the emulator goes on, then stops cleanly."""
    proc = _start()
    try:
        uri = _ready(proc)
        proc.stdout.close()  # as head does after its one line
        proc.stdout = None
        host, port = uri.removeprefix("udp://").split(":")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(5)
        for k in range(20):  # status lines meanwhile hit the closed pipe; every echo still comes back
            payload = f"e{k}".encode()
            sock.sendto(crtp.encode(crtp.LINKCTRL, crtp.LINK_ECHO, payload), (host, int(port)))
            while crtp.parse(sock.recv(64)).data != payload:
                pass
        proc.send_signal(signal.SIGINT)  # its "stopped:" line goes to the closed pipe too
        _, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err[-2000:]
        assert "Broken pipe" not in err and "cannot listen" not in err and "Traceback" not in err
    finally:
        proc.kill()


def test_emulators_on_different_ports_draw_different_noise_and_one_port_the_same():
    """A swarm is one emulator per port and drone, all from one profile: each must fly its own noise."""
    from tornadodrone.link.emulate import port_seed

    seeds = {port_seed(0, port) for port in range(19850, 19860)}
    assert len(seeds) == 10 and port_seed(0, 19850) == port_seed(0, 19850) != port_seed(1, 19850)
