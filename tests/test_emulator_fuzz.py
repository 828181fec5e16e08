"""Hostile traffic: 100 000 random and truncated datagrams, after which cflib still connects and flies."""

import socket
import struct

import numpy as np
import power_switch
import pytest

from tornadodrone.link import crtp
from tornadodrone.link.emulator import CrazyflieEmulator
from tornadodrone.profiles import load_profile, resolve_scenarios

N_DATAGRAMS = 100_000
BURST = 100  # datagrams in flight at once: fits the receive buffer
pytestmark = pytest.mark.slow


def _valid_packets() -> list[bytes]:
    """One well-formed datagram per command the emulator decodes (to be truncated and corrupted)."""
    g, hl = crtp.COMMANDER_GENERIC, crtp.SETPOINT_HL
    pk = [
        (g, 0, struct.pack("<B4f", crtp.SETPOINT_POSITION, 0.1, 0.2, 0.5, 10.0)),
        (g, 0, struct.pack("<B4f", crtp.SETPOINT_HOVER, 0.1, 0.0, 5.0, 0.4)),
        (g, 0, struct.pack("<B4f", crtp.SETPOINT_VELOCITY_WORLD, 0.1, 0.0, 0.1, 0.0)),
        (g, 0, struct.pack("<B4f", crtp.SETPOINT_ZDISTANCE, 1.0, 1.0, 0.0, 0.4)),
        (g, 0, struct.pack("<B9hI3h", crtp.SETPOINT_FULL_STATE, 100, 0, 500, *[0] * 6, 0, 0, 0, 0)),
        (g, 0, struct.pack("<BfffHB", crtp.SETPOINT_MANUAL, 0.0, 0.0, 0.0, 30000, 0)),
        (g, 1, struct.pack("<BI", crtp.META_NOTIFY_SETPOINT_STOP, 0)),
        (crtp.COMMANDER, 0, struct.pack("<fffH", 1.0, 1.0, 0.0, 40000)),
        (hl, 0, struct.pack("<BBff?f", crtp.HL_TAKEOFF_2, 0, 0.5, 0.0, False, 1.0)),
        (hl, 0, struct.pack("<BBBBfffff", crtp.HL_GO_TO_2, 0, 1, 0, 0.2, 0.0, 0.0, 0.0, 1.0)),
        (hl, 0, struct.pack("<BBBBIB", crtp.HL_DEFINE_TRAJECTORY, 1, 1, 0, 0, 2)),
        (hl, 0, struct.pack("<BBBBBBf", crtp.HL_START_TRAJECTORY_2, 0, 1, 0, 0, 1, 1.0)),
        (crtp.MEM, crtp.MEM_CH_WRITE, struct.pack("<BI", 0, 0) + bytes(range(20))),
        (crtp.MEM, crtp.MEM_CH_READ, struct.pack("<BIB", 0, 0, 20)),
        (crtp.MEM, crtp.MEM_CH_INFO, bytes([crtp.MEM_INFO_DETAILS, 0])),
        (crtp.LOGGING, crtp.LOG_CH_SETTINGS, bytes([crtp.LOG_CREATE_BLOCK_V2, 3, 7, 0, 0, 8, 1, 0])),
        (crtp.LOGGING, crtp.LOG_CH_SETTINGS, bytes([crtp.LOG_START, 3, 1])),
        (crtp.LOGGING, crtp.LOG_CH_TOC, bytes([crtp.TOC_ITEM_V2, 5, 0])),
        (crtp.PARAM, crtp.PARAM_CH_READ, bytes([3, 0])),
        (crtp.PARAM, crtp.PARAM_CH_WRITE, bytes([3, 0, 1])),
        (crtp.PARAM, crtp.PARAM_CH_MISC, bytes([crtp.MISC_SETBYNAME]) + b"led\0bitmask\0" + bytes([8, 1])),
        (crtp.PARAM, crtp.PARAM_CH_MISC, bytes([crtp.MISC_PERSISTENT_GET_STATE, 10, 0])),
        (crtp.LOCALIZATION, crtp.LOC_CH_GENERIC, bytes([crtp.LOC_EXT_POSE]) + struct.pack("<7f", *[0.1] * 7)),
        (crtp.SUPERVISOR, crtp.SUP_CH_COMMAND, bytes([crtp.SUP_ARM, 1])),
        (crtp.PLATFORM, crtp.PLATFORM_VERSION, bytes([0])),
        (crtp.LINKCTRL, crtp.LINK_ECHO, b"echo"),
    ]
    return [crtp.encode(p, c, d) for p, c, d in pk]


def _datagrams(rng: np.random.Generator, n: int, valid: list[bytes]):
    """Random bytes of length 0..40, truncated valid packets, and valid packets with random bytes flipped."""
    for _ in range(n):
        kind = rng.integers(3)
        if kind == 0:
            yield rng.bytes(int(rng.integers(0, 41)))
        else:
            base = bytearray(valid[int(rng.integers(len(valid)))])
            if kind == 1:
                yield bytes(base[: int(rng.integers(0, len(base) + 1))])
            else:
                for _ in range(int(rng.integers(1, 4))):
                    base[int(rng.integers(len(base)))] = int(rng.integers(256))
                yield bytes(base)


CONNECT_DEADLINE_S = 120  # cflib's open_link waits forever; a connect that hangs must fail the test, not CI


def _open_within(scf, emu: CrazyflieEmulator, deadline_s: float) -> None:
    """``scf.open_link()`` in a thread; fail with the emulator's counters if it has not connected by the deadline."""
    import threading

    opener = threading.Thread(target=scf.open_link, daemon=True)
    opener.start()
    opener.join(deadline_s)
    if opener.is_alive():
        pytest.fail(f"cflib did not connect within {deadline_s} s after the fuzz: {emu.counters}, peer {emu.peer}")


def test_100k_hostile_datagrams_then_cflib_connects_and_flies(tmp_path):
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    env = load_profile(resolve_scenarios("spl")[0]).env
    env = env.model_copy(update={"pad": env.pad.model_copy(update={"size_m": 0.02, "top_height_m": 0.02})})
    rng = np.random.default_rng(15)
    with CrazyflieEmulator(env, port=0, drone_start_m=(-0.8, 0.0)) as emu:
        fuzz = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        fuzz.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 16)
        sent = 0
        for datagram in _datagrams(rng, N_DATAGRAMS, _valid_packets()):
            fuzz.sendto(datagram, emu.addr)
            sent += 1
            if sent % BURST == 0:  # let the emulator catch up, so that the kernel drops none of them
                c = emu.counters
                assert emu.wait_for(lambda e, n=sent: e.counters.received >= n, 10), (sent, c)
        c = emu.counters
        print(f"fuzz: sent {sent}, received {c.received}, garbage {c.garbage}, rejected {c.rejected}, "
              f"resets {c.resets}")  # fmt: skip
        assert sent == c.received == N_DATAGRAMS and c.garbage > 10_000
        assert all(t.is_alive() for t in emu._threads)
        fuzz.close()
        assert emu.wait_for(lambda e: e.peer is None and not e.motors, 5)  # the fuzzer's port closed; watchdog cut
        assert np.isfinite(emu.world.pos).all()

        cflib.crtp.init_drivers()
        # the fuzzer may have locked the drone (an emergency stop, stabilizer.stop, a disarm in flight) or
        # powered its STM down, as any client may: reboot it, as its user would
        power_switch.reboot(emu)
        assert emu.wait_for(lambda e: e.peer is None, 5)
        scf = SyncCrazyflie(emu.uri, cf=Crazyflie(rw_cache=None))
        _open_within(scf, emu, CONNECT_DEADLINE_S)
        try:
            cf = scf.cf
            cf.supervisor.send_arming_request(True)
            assert emu.wait_for(lambda e: e.armed and not e.locked and not e._param("stabilizer", "stop"), 3)
            z0 = emu.world.pos[0, 2]
            cf.high_level_commander.takeoff(0.6, 1.5)
            assert emu.wait_for(lambda e: e.world.pos[0, 2] > z0 + 0.45, 8)
            cf.high_level_commander.land(0.0, 1.5)
            assert emu.wait_for(lambda e: not e.motors, 8)
        finally:
            scf.close_link()
