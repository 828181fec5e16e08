"""The emulator's link under cflib: `python benchmarks/bench_emulator.py [--sessions 50] [--bursts 10]`.

Serves one emulated Crazyflie in this process and, from a separate client process as a user's
program would be, (1) opens and closes ``--sessions`` cflib sessions back to back (each one a
full connect: TOCs from a cache, params, memories), and (2) sends ``--bursts`` bursts of 1000
link-echo packets of 4 and of 28 bytes, as cflib's sys_test/test_link.py does. Prints how many
succeed, and the medians of connect time and echo throughput.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

from tornadodrone.link.emulate import emulator_env, load_emulate_config
from tornadodrone.link.emulator import CrazyflieEmulator
from tornadodrone.profiles import resolve_profile

CLIENT = r"""
import statistics, struct, sys, tempfile, time
import cflib.crtp
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
from cflib.crtp.crtpstack import CRTPPacket, CRTPPort

uri, sessions, bursts = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
cflib.crtp.init_drivers()
ok, connect_s = 0, []
with tempfile.TemporaryDirectory() as cache:
    for _ in range(sessions):
        t = time.perf_counter()
        try:
            with SyncCrazyflie(uri, cf=Crazyflie(rw_cache=cache)) as scf:
                connect_s.append(time.perf_counter() - t)
                ok += scf.is_link_open()
        except Exception as exc:  # a failed connect is what we count
            print("session failed:", exc)
print(f"sessions: {ok} of {sessions} connected; median connect {statistics.median(connect_s) * 1000:.0f} ms")
for size in (4, 28):
    good, rates = 0, []
    for _ in range(bursts):
        link = cflib.crtp.get_link_driver(uri, link_error_callback=lambda e: None)
        t = time.perf_counter()
        for i in range(1000):
            pk = CRTPPacket(); pk.set_header(CRTPPort.LINKCTRL, 0)
            pk.data = struct.pack("<" + "I" * (size // 4), *[i] * (size // 4))
            link.send_packet(pk)
        got = []
        while len(got) < 1000:
            pk = link.receive_packet(2.0)
            if pk is None:
                break
            if pk.port == CRTPPort.LINKCTRL and pk.channel == 0:
                got.append(struct.unpack("<I", pk.data[:4])[0])
        rates.append(len(got) / (time.perf_counter() - t))
        good += got == list(range(1000))
        link.close()
    print(f"echo bursts of 1000 x {size} B: {good} of {bursts} complete and in order; "
          f"median {statistics.median(rates):.0f} packets/s")
"""

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--sessions", type=int, default=50)
    ap.add_argument("--bursts", type=int, default=10)
    args = ap.parse_args()
    cfg = load_emulate_config(resolve_profile("emulator", "flight"), {})
    with CrazyflieEmulator(emulator_env(cfg), port=0, drone_start_m=cfg.drone_start_m, decks=cfg.decks) as emu:
        subprocess.run([sys.executable, "-c", CLIENT, emu.uri, str(args.sessions), str(args.bursts)], check=True)
        c = emu.counters
        print(f"emulator: {c.links} links, {c.foreign} foreign, {c.tx_dropped} dropped on the downlink, "
              f"{c.late_s * 1000:.0f} ms skipped behind real time")  # fmt: skip
