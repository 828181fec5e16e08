"""Fly the emulated Crazyflie with plain cflib: `python examples/cflib_emulator.py`.

Starts ``tornado emulate`` on a free UDP port, waits for its ``ready: udp://HOST:PORT`` line,
then connects with cflib exactly as to a real Crazyflie (only the URI differs): takes off to
0.5 m with the high-level commander, lands, reading the onboard state estimate from the log
stream at each stage, and stops the emulator with Ctrl-C's signal.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import cflib.crtp
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
from cflib.crazyflie.syncLogger import SyncLogger


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def height_when(scf: SyncCrazyflie, reached, timeout_s: float = 20.0) -> float:
    """The onboard estimate's z [m] at the first log packet where ``reached(z)`` holds.

    Waits on the drone's own telemetry, not on a clock: under load the emulated world may run
    slower than real time.
    """
    config = LogConfig(name="z", period_in_ms=20)
    config.add_variable("stateEstimate.z", "float")
    deadline = time.monotonic() + timeout_s
    with SyncLogger(scf, config) as logger:
        for _, data, _ in logger:
            z = data["stateEstimate.z"]
            if reached(z) or time.monotonic() > deadline:
                return z
    return float("nan")


if __name__ == "__main__":
    port = free_port()
    emulator = subprocess.Popen([sys.executable, "-m", "tornadodrone", "emulate", "--port", str(port)],
                                stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        line = emulator.stdout.readline()  # the emulator's first line says where it listens
        if not line.startswith("ready: "):
            sys.exit(f"emulator did not start: {line!r}")
        uri = line.removeprefix("ready: ").split()[0]  # "ready: udp://HOST:PORT  (what it flies)"
        cflib.crtp.init_drivers()
        with SyncCrazyflie(uri, cf=Crazyflie(rw_cache=None)) as scf:
            print(f"connected to {uri}; on the floor at z = {height_when(scf, lambda z: True):.3f} m")
            commander = scf.cf.high_level_commander
            scf.cf.platform.send_arming_request(True)
            commander.takeoff(0.5, 2.0)
            print(f"hovering at z = {height_when(scf, lambda z: z > 0.45):.3f} m")
            commander.land(0.0, 2.0)
            z = height_when(scf, lambda z: z < 0.05)
            print(f"landed at z = {z:.3f} m" if z < 0.05 else f"not down after 20 s: z = {z:.3f} m")
            commander.stop()
    finally:
        emulator.send_signal(signal.SIGINT)
        emulator.wait(timeout=30)
