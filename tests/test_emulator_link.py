"""The emulator's link holds what cflib's own link test and a reconnecting program ask of it.

cflib's ``sys_test/single_cf_grounded/test_link.py`` (from the sdist ``make cflib-examples``
unpacks) measures a Crazyflie's link: a burst of 1000 echo packets, each answered in order, and
the round-trip latency. Its ``bandwidth`` and ``latency`` methods run here unmodified, on the
emulator's URI, with the thresholds it sets for a radio link (over 450 packets/s, under 8 ms).
"""

import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from tornadodrone.link import crtp
from tornadodrone.link.emulate import emulator_env, load_emulate_config
from tornadodrone.link.emulator import IP_RECVERR, TX_QUEUE, CrazyflieEmulator, send_past_refusals
from tornadodrone.profiles import resolve_profile

ROOT = Path(__file__).resolve().parents[1]
SYS_TEST = ROOT / "build" / "cflib" / "src" / "sys_test" / "single_cf_grounded"
CFG = load_emulate_config(resolve_profile("emulator", "flight"), {})
pytestmark = pytest.mark.slow

LINK_TEST = """
import sys
sys.path.insert(0, sys.argv[1])
from test_link import TestLink

uri, tries = sys.argv[2], int(sys.argv[3])
test = TestLink()
test.setUp()
passed = 0
for _ in range(tries):
    bandwidths = [test.bandwidth(uri, size, 1000) for size in (4, 28)]  # asserts every echo, in order
    latencies = [test.latency(uri, size, 200) for size in (4, 28)]
    passed += min(bandwidths) > 450 and max(latencies) < 8  # test_link.py's radio thresholds
print(f"passed {passed} of {tries}", flush=True)
"""


@pytest.fixture
def emu():
    with CrazyflieEmulator(emulator_env(CFG), port=0, drone_start_m=CFG.drone_start_m, decks=CFG.decks) as e:
        yield e


@pytest.mark.skipif(not SYS_TEST.is_dir(), reason="run tools/fetch_cflib_examples.sh (make test does)")
def test_cflib_link_test_passes_ten_of_ten(emu):
    proc = subprocess.run([sys.executable, "-c", LINK_TEST, str(SYS_TEST), emu.uri, "10"], capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PYTHONUNBUFFERED": "1"})  # fmt: skip
    assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-3000:])
    assert "passed 10 of 10" in proc.stdout, proc.stdout[-2000:]
    assert emu.counters.tx_dropped == 0 and emu.counters.foreign == 0


def test_a_client_that_reconnects_at_once_loses_no_datagram(emu):
    """Each new socket's first datagram arrives before the emulator has noticed the last one close."""
    for k in range(50):
        c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        c.connect(emu.addr)
        c.settimeout(2.0)
        c.send(crtp.encode(crtp.LINKCTRL, crtp.LINK_ECHO, k.to_bytes(2, "little")))
        while True:
            pk = crtp.parse(c.recv(64))
            if pk and (pk.port, pk.channel) == (crtp.LINKCTRL, crtp.LINK_ECHO):
                break
        assert pk.data == k.to_bytes(2, "little")
        c.close()
    assert emu.counters.links == 50 and emu.counters.foreign == 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="IP_RECVERR is Linux's")
def test_a_refusal_for_an_earlier_datagram_does_not_lose_the_next_one():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.IPPROTO_IP, IP_RECVERR, 1)
    closed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    closed.bind(("127.0.0.1", 0))
    closed_addr = closed.getsockname()
    closed.close()
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    client.settimeout(5.0)
    with sock, client:
        sock.sendto(b"stale", closed_addr)  # loopback answers port-unreachable before sendto returns
        assert send_past_refusals(sock, b"reply", client.getsockname()) == {closed_addr}
        assert client.recv(64) == b"reply"
        sock.sendto(b"stale", closed_addr)
        assert send_past_refusals(sock, b"again", closed_addr) == {closed_addr}  # the peer itself is gone


def test_replies_left_for_a_departed_client_cost_the_next_one_nothing(emu):
    """A client leaves with a full downlink queue; the one after it gets every reply of its own.

    Left queued, the departed client's replies held the next client's back or crowded them out of
    the full queue; sent on, each earned a port-unreachable that cost the next send (see the test
    above). cflib waits forever for a lost reply.
    """
    asked = 0
    for trial in range(3):
        gone = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        gone.connect(emu.addr)
        for k in range(TX_QUEUE + 500):  # more than the downlink queue holds: it is full when the client leaves
            gone.send(crtp.encode(crtp.LINKCTRL, crtp.LINK_ECHO, (k % 1000).to_bytes(2, "little")))
        asked += TX_QUEUE + 500
        assert emu.wait_for(lambda e, n=asked: e.counters.packets >= n, 10)
        gone.close()
        links = emu.counters.links
        c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        c.connect(emu.addr)
        c.settimeout(5.0)
        echoes = []
        c.send(crtp.encode(crtp.LINKCTRL, crtp.LINK_ECHO, (1000).to_bytes(2, "little")))
        # count drops from the new client's claim on: until then the link's pings to the departed
        # client still meet its full queue, and each of those is dropped
        assert emu.wait_for(lambda e, n=links: e.counters.links > n, 10)
        dropped = emu.counters.tx_dropped
        for k in range(1, 100):
            c.send(crtp.encode(crtp.LINKCTRL, crtp.LINK_ECHO, (1000 + k).to_bytes(2, "little")))
        for _ in range(100 + 300):  # the link's pings (10 a second) keep coming: 30 s of them means a reply was lost
            pk = crtp.parse(c.recv(64))
            if pk and (pk.port, pk.channel) == (crtp.LINKCTRL, crtp.LINK_ECHO):
                echoes.append(int.from_bytes(pk.data, "little"))
            if len(echoes) == 100:
                break
        assert echoes == list(range(1000, 1100)), trial
        assert emu.counters.tx_dropped == dropped  # none of the new client's replies was crowded out
        asked += 100
        c.close()
        assert emu.wait_for(lambda e: e.peer is None, 5)


def test_back_to_back_cflib_sessions_all_connect(emu):
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    cflib.crtp.init_drivers()
    sessions = 10  # each close waits out cflib's 1 s receive timeout; benchmarks/bench_emulator.py runs 50
    with tempfile.TemporaryDirectory() as cache:
        for _ in range(sessions):
            with SyncCrazyflie(emu.uri, cf=Crazyflie(rw_cache=cache)) as scf:
                assert scf.cf.param.get_value("deck.bcFlow2") == "1"
    assert emu.counters.links == sessions and emu.counters.foreign == 0
