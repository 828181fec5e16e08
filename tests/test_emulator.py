"""The Crazyflie emulator's protocol and firmware rules, over raw UDP and through cflib.

Raw-socket tests speak CRTP directly (what a hostile or broken client can send); the cflib
tests use the real library in-process. Every wait is on the emulator's own state or a reply.
"""

import math
import socket
import struct
import threading

import numpy as np
import power_switch
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tornadodrone.link import crtp
from tornadodrone.link import firmware_commander as fc
from tornadodrone.link import firmware_toc as toc
from tornadodrone.link.emulator import (
    CUT_AFTER_S,
    EMULATOR_HZ,
    FLOOR_REST_Z_M,
    IS_FLYING_HYSTERESIS_S,
    LEVEL_AFTER_S,
    NEWCOMER_WAIT_S,
    CrazyflieEmulator,
)
from tornadodrone.profiles import load_profile, resolve_scenarios

START = (-0.8, 0.0)


def _env(scenario="spl", tiny_pad=True):
    env = load_profile(resolve_scenarios(scenario)[0]).env
    if tiny_pad:
        env = env.model_copy(update={"pad": env.pad.model_copy(update={"size_m": 0.02, "top_height_m": 0.02})})
    return env


@pytest.fixture
def emu():
    with CrazyflieEmulator(_env(), port=0, drone_start_m=START, trace=True) as e:
        yield e


@pytest.fixture
def emu_room():
    with CrazyflieEmulator(_env(), port=0, drone_start_m=START, room_m=(5.0, 5.0, 2.5)) as e:
        yield e


class Client:
    """A raw CRTP-over-UDP client."""

    def __init__(self, emu):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(emu.addr)
        self.sock.settimeout(2.0)

    def send(self, port, channel, data=b""):
        self.sock.send(crtp.encode(port, channel, data))

    def raw(self, datagram):
        self.sock.send(datagram)

    def expect(self, port, channel, prefix=b""):
        """The next packet on (port, channel) whose payload starts with ``prefix`` (2 s timeout)."""
        while True:
            pk = crtp.parse(self.sock.recv(64))
            if pk and not pk.null and (pk.port, pk.channel) == (port, channel) and pk.data.startswith(prefix):
                return pk.data

    def arm(self):
        self.send(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND, bytes([crtp.SUP_ARM, 1]))
        assert self.expect(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND) == bytes([crtp.SUP_ARM | 0x80, 1, 1])

    def position(self, x, y, z, yaw=0.0):
        self.send(crtp.COMMANDER_GENERIC, 0, struct.pack("<B4f", crtp.SETPOINT_POSITION, x, y, z, yaw))

    def close(self):
        self.sock.close()


# ---------------------------------------------------------------------- pure parsing (property tests)
@given(st.binary(max_size=64))
def test_parse_never_raises_and_rejects_only_impossible_datagrams(datagram):
    pk = crtp.parse(datagram)
    assert (pk is None) == (len(datagram) == 0 or len(datagram) > 31)
    if pk is not None and not pk.null:
        assert 0 <= pk.port <= 15 and 0 <= pk.channel <= 3 and pk.data == datagram[1:]


@given(st.integers(0, 15), st.integers(0, 3), st.binary(max_size=30))
def test_encode_parse_round_trip(port, channel, data):
    pk = crtp.parse(crtp.encode(port, channel, data))
    assert (pk.port, pk.channel, pk.data) == (port, channel, data)


@settings(max_examples=500)
@given(st.binary(min_size=1, max_size=30))
def test_setpoint_decoding_raises_only_its_own_errors_and_returns_finite_setpoints(data):
    try:
        sp = fc.decode_generic(data, 36000)
    except (struct.error, ValueError):
        return
    for field in (sp.pos_m, sp.vel_mps, sp.acc_mps2):
        assert field is None or all(math.isfinite(v) for v in field)


@given(st.floats(width=32, allow_nan=True, allow_infinity=True), st.integers(0, 2))
def test_non_finite_position_setpoints_are_rejected(value, axis):
    xyz = [0.1, 0.2, 0.3]
    xyz[axis] = value
    data = struct.pack("<B4f", crtp.SETPOINT_POSITION, *xyz, 0.0)
    if math.isfinite(value):
        assert fc.decode_generic(data, 36000).kind == "position"
    else:
        with pytest.raises(fc.NonFinite):
            fc.decode_generic(data, 36000)


@pytest.mark.parametrize(("kind", "legacy", "fields"), [
    (crtp.SETPOINT_VELOCITY_WORLD, crtp.SETPOINT_VELOCITY_WORLD_LEGACY, lambda r: (0.1, 0.0, 0.0, r)),
    (crtp.SETPOINT_ZDISTANCE, crtp.SETPOINT_ZDISTANCE_LEGACY, lambda r: (0.0, 0.0, r, 0.5)),
    (crtp.SETPOINT_HOVER, crtp.SETPOINT_HOVER_LEGACY, lambda r: (0.1, 0.0, r, 0.5)),
])  # fmt: skip
def test_a_positive_yaw_rate_turns_left_in_the_new_types_and_in_the_legacy_ones(kind, legacy, fields):
    """cflib sends ``yawrate`` in types 8-10 and ``-yawrate`` in the legacy 1, 2, 5 (commander.py)."""
    new = fc.decode_generic(struct.pack("<B4f", kind, *fields(30.0)), 36000)
    old = fc.decode_generic(struct.pack("<B4f", legacy, *fields(-30.0)), 36000)
    assert new.yawrate_rad_s == pytest.approx(math.radians(30.0)) == old.yawrate_rad_s


def test_quaternion_decompression_recovers_cflib_compression():
    from cflib.utils.encoding import compress_quaternion

    q = np.array([0.1, -0.2, 0.3, 0.9])
    q /= np.linalg.norm(q)
    back = fc.decompress_quaternion(compress_quaternion(q))
    assert np.allclose(back, q, atol=3e-3)


@pytest.mark.parametrize(("sideways", "clockwise", "centre", "end", "yaw_end"), [
    (False, False, (0.0, 0.5), (0.5, 0.5), math.pi / 2),  # forward, counter-clockwise: the centre on the left
    (False, True, (0.0, -0.5), (0.5, -0.5), -math.pi / 2),  # forward, clockwise: on the right
    (True, False, (-0.5, 0.0), (-0.5, 0.5), math.pi / 2),  # sideways: behind, the drone facing away from it
])  # fmt: skip
def test_a_spiral_is_a_quarter_circle_about_its_centre_ending_where_the_firmware_ends_it(sideways, clockwise, centre,
                                                                                          end, yaw_end):  # fmt: skip
    traj = fc.spiral_trajectory(np.array([0.0, 0.0, 1.0]), 0.0, sideways, clockwise, math.pi / 2, 0.5, 0.5, 0.2, 2.0)
    pos, yaw, done = fc.trajectory_point(traj, 2.0)
    assert done and np.allclose(pos, [*end, 1.2], atol=1e-9) and abs(yaw - yaw_end) < 1e-9
    start, yaw0, _ = fc.trajectory_point(traj, 0.0)
    assert np.allclose(start, [0, 0, 1]) and abs(yaw0) < 1e-12
    radii = [np.linalg.norm(fc.trajectory_point(traj, t)[0][:2] - centre) for t in np.linspace(0, 2, 21)]
    assert max(abs(r - 0.5) for r in radii) < 0.01  # the polynomial approximates the arc within 1 cm
    heights = [fc.trajectory_point(traj, t)[0][2] for t in (0.5, 1.0, 1.5)]
    assert np.allclose(heights, [1.05, 1.1, 1.15], atol=1e-9)  # the ascent is linear in time
    wide = fc.spiral_trajectory(np.zeros(3), 0.0, False, False, 10.0, -1.0, 0.3, 0.0, 1.0)  # as the firmware clamps
    assert np.allclose(wide.coeffs, fc.spiral_trajectory(np.zeros(3), 0.0, False, False, 2 * math.pi, 0.0, 0.3, 0.0,
                                                         1.0).coeffs)  # fmt: skip


def test_trajectory_evaluation_follows_its_polynomials():
    coeffs = np.zeros((2, 4, 8))
    coeffs[0, 0, 1] = 1.0  # x = t over 1 s
    coeffs[1, 0, 0], coeffs[1, 1, 1] = 1.0, 2.0  # then x = 1, y = 2 t
    mem = b"".join(np.append(c.reshape(-1), d).astype("<f4").tobytes() for c, d in zip(coeffs, [1.0, 0.5], strict=True))
    traj = fc.parse_poly4d(mem, 0, 2)
    assert np.allclose(fc.trajectory_point(traj, 0.5)[0], [0.5, 0, 0])
    assert np.allclose(fc.trajectory_point(traj, 1.25)[0], [1.0, 0.5, 0])
    assert fc.trajectory_point(traj, 2.0)[2]
    with pytest.raises(ValueError):
        fc.parse_poly4d(mem, 100, 2)  # past the memory's end


def test_every_log_variable_has_a_value():
    emu = CrazyflieEmulator(_env(), port=0)
    try:
        assert len(emu._log_values()) == len(toc.LOG_TOC)
    finally:
        emu.sock.close()


# ---------------------------------------------------------------------- raw link
@pytest.mark.slow
def test_a_one_byte_datagram_does_not_kill_the_receive_thread(emu):
    c = Client(emu)
    for garbage in (b"\x00", b"\x5c", b"", b"\x70", b"\x80", bytes(40), b"\x2e\x01", b"\x4c\x02\x00"):
        c.raw(garbage)
    c.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"still there?")
    assert c.expect(crtp.LINKCTRL, crtp.LINK_ECHO) == b"still there?"
    assert emu.counters.garbage >= 4 and all(t.is_alive() for t in emu._threads)
    c.close()


@pytest.mark.slow
def test_console_banner_and_link_source(emu):
    c = Client(emu)
    c.send(crtp.LINKCTRL, crtp.LINK_SOURCE, b"\0")
    assert c.expect(crtp.LINKCTRL, crtp.LINK_SOURCE).startswith(b"Bitcraze Crazyflie")
    assert emu.console and emu.console[0].startswith("SYS: Crazyflie emulated")
    c.close()


@pytest.mark.slow
def test_nan_setpoint_is_rejected_and_the_state_stays_finite(emu):
    c = Client(emu)
    c.arm()
    for _ in range(500):  # a stream of setpoints, as a flight sends them (one alone: the watchdog holds at 0.5 s)
        c.position(-0.8, 0.0, 0.5)
        if emu.wait_for(lambda e: e.world.pos[0, 2] > 0.3, 0.02):
            break
    assert emu.world.pos[0, 2] > 0.3
    c.position(-0.8, 0.0, 0.5)
    before = emu.counters.rejected
    c.position(float("nan"), 0.0, 0.5)
    c.position(0.0, float("inf"), 0.5)
    assert emu.wait_for(lambda e: e.counters.rejected == before + 2, 2)
    assert np.isfinite(emu.target).all() and abs(emu.target[0] + 0.8) < 1e-6
    c.position(-0.8, 0.0, 0.5)  # still flying on the finite one
    assert emu.wait_for(lambda e: np.isfinite(e.world.pos).all() and e.motors, 1)
    c.close()


@pytest.mark.slow
def test_huge_finite_setpoints_keep_the_state_finite_and_the_threads_alive(emu):
    c = Client(emu)
    c.arm()
    big = 3.0e38
    kinds = [
        (crtp.SETPOINT_VELOCITY_WORLD, (big, -big, big, big)),
        (crtp.SETPOINT_HOVER, (big, big, -big, big)),
        (crtp.SETPOINT_POSITION, (big, -big, big, big)),
        (crtp.SETPOINT_ZDISTANCE, (big, big, big, -big)),
    ]
    for kind, values in kinds:
        n = emu.counters.packets
        c.send(crtp.COMMANDER_GENERIC, 0, struct.pack("<B4f", kind, *values))
        assert emu.wait_for(lambda e, n=n: e.counters.packets > n, 1)
        t = emu.now()
        assert emu.wait_for(lambda e, t=t: e.now() > t + 0.2, 1)  # a few ticks on it
    c.send(crtp.COMMANDER, 0, struct.pack("<fffH", big, big, big, 65535))
    t0 = emu.now()
    assert emu.wait_for(lambda e: e.now() > t0 + 1.0, 3)
    assert all(t.is_alive() for t in emu._threads)
    assert np.isfinite(emu.world.pos).all() and np.isfinite(emu.target).all() and math.isfinite(emu.target_yaw_rad)
    assert (np.abs(emu.target[:2]) <= emu.arena_m[:2]).all()
    assert any(line.startswith("CMDR: target (") and "clipped to the arena" in line for line in emu.console)
    c.close()


def test_a_target_below_the_floor_is_clipped_there_without_a_console_line(emu):
    c = Client(emu)
    c.arm()
    n = emu.counters.packets
    c.send(crtp.COMMANDER_GENERIC, 0, struct.pack("<B4f", crtp.SETPOINT_POSITION, 0.0, 0.0, -0.5, 0.0))  # landing
    assert emu.wait_for(lambda e: e.counters.packets > n and e.motors, 1)
    assert emu.wait_for(lambda e: e.target[2] == 0.0, 1)
    c.send(crtp.COMMANDER_GENERIC, 0, struct.pack("<B4f", crtp.SETPOINT_POSITION, 0.0, 0.0, 99.0, 0.0))  # the ceiling
    assert emu.wait_for(lambda e: any("clipped to the arena" in line for line in e.console), 1)
    assert not any("clipped" in line and "-0.50" in line for line in emu.console)
    c.close()


@pytest.mark.slow
def test_watchdog_holds_after_half_a_second_and_cuts_after_two(emu):
    c = Client(emu)
    c.arm()
    c.position(-0.8, 0.0, 0.6)
    assert emu.wait_for(lambda e: e.world.pos[0, 2] > 0.4, 10)
    n = emu.setpoints_received
    c.position(-0.8, 0.0, 0.6)
    assert emu.wait_for(lambda e: e.setpoints_received > n, 1)
    t_last = emu.last_setpoint_s
    assert emu.wait_for(lambda e: not e.motors, 4)
    t_level = next(t for t, what in emu.events if what.startswith("CMDR: no setpoint") and t >= t_last)
    t_cut = next(t for t, what in emu.events if what.startswith("CMDR: motors off (setpoint watchdog"))
    dt = 1 / 120  # one emulator tick
    assert LEVEL_AFTER_S <= t_level - t_last < LEVEL_AFTER_S + 2 * dt
    assert CUT_AFTER_S <= t_cut - t_last < CUT_AFTER_S + 2 * dt
    assert emu.wait_for(lambda e: e.world.pos[0, 2] < 0.05, 5)  # falls to the floor
    # and the supervisor locks it (free fall, then locked): no arming, no motors until a reboot
    assert emu.locked and "SUP: locked (setpoint watchdog, 2 s without setpoints), reboot required" in emu.console
    c.send(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND, bytes([crtp.SUP_ARM, 1]))
    assert c.expect(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND) == bytes([crtp.SUP_ARM | 0x80, 0, 0])  # refused
    n = emu.setpoints_received
    c.position(-0.8, 0.0, 0.6)
    assert emu.wait_for(lambda e: e.setpoints_received > n, 1) and not emu.motors
    c.close()


@pytest.mark.slow
def test_half_a_second_without_setpoints_levels_the_drone_out_and_it_coasts_on_at_its_height(emu):
    """supervisor.c's WarningLevelOut: x and y uncontrolled, roll and pitch level, z as the last setpoint set it.
    bitcraze's setpoint_mixing sends hover setpoints 2 s apart, so its drone coasts between them."""
    c = Client(emu)
    c.arm()

    def hover(vx):
        c.send(crtp.COMMANDER_GENERIC, 0, struct.pack("<B4f", crtp.SETPOINT_HOVER, vx, 0.0, 0.0, 0.5))

    for _ in range(2000):  # climb and hold 0.5 m, then move at 0.4 m/s for 1.5 s, streaming at about 50 Hz
        hover(0.0)
        t = emu.now()
        if emu.wait_for(lambda e: abs(e.world.pos[0, 2] - 0.5) < 0.03 and np.abs(e.world.vel[0]).max() < 0.05, 0.02):
            break
    t_start = emu.now()
    while emu.now() < t_start + 1.5:
        hover(0.4)
        t = emu.now()
        emu.wait_for(lambda e, t=t: e.now() > t + 0.02, 1)
    assert emu.world.vel[0, 0] > 0.3
    n = len(emu.events)
    assert emu.wait_for(lambda e: any(w.startswith("CMDR: no setpoint") for _, w in list(e.events)[n:]), 2)
    x_level = float(emu.world.pos[0, 0])
    t = emu.now()
    assert emu.wait_for(lambda e: e.now() > t + 1.0, 3)  # one more second, well before the 2 s cut
    assert emu.motors and emu.world.pos[0, 0] - x_level > 0.25  # it coasted on (holding, it would stop at once)
    assert abs(emu.world.pos[0, 2] - 0.5) < 0.1  # at the hover setpoint's height
    c.close()


def test_the_multi_ranger_measures_the_room_walls_turned_with_the_drone_and_nothing_out_of_reach():
    from tornadodrone.link.emulator import RANGER_NO_TARGET_MM, room_ranges_mm

    level = np.array([0.0, 0.0, 0.0, 1.0])
    room = (5.0, 5.0, 2.5)
    front, back, left, right, up = room_ranges_mm(np.array([-0.8, 0.5, 1.0]), level, room)
    assert np.allclose([front, back, left, right, up], [3300, 1700, 2000, 3000, 1500])
    yawed = Rotation.from_euler("z", 90, degrees=True).as_quat()  # front now looks along +y
    assert np.allclose(room_ranges_mm(np.array([0.0, 0.0, 1.0]), yawed, room)[:2], [2500, 2500])
    far = room_ranges_mm(np.array([0.0, 0.0, 1.0]), level, (20.0, 20.0, 2.5))
    assert list(far[:4]) == [RANGER_NO_TARGET_MM] * 4 and far[4] == 1500  # walls beyond the sensors' 4 m
    assert (room_ranges_mm(np.zeros(3), level, None) == RANGER_NO_TARGET_MM).all()  # open space


def test_cflibs_multiranger_reads_the_emulated_room(emu_room):
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
    from cflib.utils.multiranger import Multiranger

    cflib.crtp.init_drivers()
    with SyncCrazyflie(emu_room.uri, cf=Crazyflie(rw_cache=None)) as scf, Multiranger(scf) as ranger:
        assert emu_room.wait_for(lambda e: ranger.front is not None and ranger.up is not None, 5)
        x0 = emu_room.drone_start_m[0]
        assert ranger.front == pytest.approx(2.5 - x0, abs=0.01) and ranger.back == pytest.approx(2.5 + x0, abs=0.01)
        assert ranger.left == pytest.approx(2.5, abs=0.01) and ranger.up == pytest.approx(2.5, abs=0.05)


def _supervisor_info(c):
    c.send(crtp.SUPERVISOR, crtp.SUP_CH_INFO, bytes([crtp.SUP_GET_STATE]))
    return struct.unpack("<H", c.expect(crtp.SUPERVISOR, crtp.SUP_CH_INFO, bytes([crtp.SUP_GET_STATE | 0x80]))[1:3])[0]


def test_supervisor_info_says_armed_can_fly_and_locked_as_the_firmware_sets_them(emu):
    """supervisor.c: bit 0 can be armed (checks passed, not armed), 1 armed, 2 auto arm, 3 can fly, 6 locked;
    bit 9, the high-level planner's plan finished, is set from power-on (planner.c: no plan is a finished one)."""
    c = Client(emu)
    assert _supervisor_info(c) == 0b10_0000_1110  # auto-armed at power-on: armed, so no longer "can be armed"
    c.send(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND, bytes([crtp.SUP_ARM, 0]))  # a disarm on the floor ...
    assert c.expect(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND) == bytes([crtp.SUP_ARM | 0x80, 1, 1])  # ... re-arms
    c.send(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND, bytes([crtp.SUP_EMERGENCY_STOP]))
    assert emu.wait_for(lambda e: e.locked, 2)
    assert _supervisor_info(c) == 0b10_0100_0100  # locked: not armed, cannot be armed, cannot fly
    c.close()


HL_ACTIVE, HL_FINISHED, HL_DISABLED, IS_FLYING = 1 << 8, 1 << 9, 1 << 10, 1 << 4


@pytest.mark.slow
def test_supervisor_info_follows_the_high_level_planner_through_take_off_hover_and_landing(emu):
    """supervisor.c bits 8 (planner flying or landing) and 9 (its plan's time is up), as cflib's Supervisor reads
    them (hl_control_active, hl_traj_finished); a low-level setpoint stops the planner (commander.c)."""
    c = Client(emu)
    c.send(crtp.SETPOINT_HL, 0, struct.pack("<BBff?f", crtp.HL_TAKEOFF_2, 0, 0.6, 0.0, False, 1.5))
    assert emu.wait_for(lambda e: e.mode == "hl" and e.motors, 2)
    t_end = emu.hl_ends_s
    if emu.now() < t_end:  # read while the take-off still runs (a loaded machine may be past it: then skip ahead)
        info = _supervisor_info(c)
        assert info & HL_ACTIVE and info & IS_FLYING and (emu.now() >= t_end or not info & HL_FINISHED)
    assert emu.wait_for(lambda e: e.now() >= t_end, 5)
    info = _supervisor_info(c)
    assert info & HL_ACTIVE and info & HL_FINISHED  # hovering at the plan's end: still the planner's
    c.send(crtp.SETPOINT_HL, 0, struct.pack("<BBff?f", crtp.HL_LAND_2, 0, 0.0, 0.0, False, 1.5))
    assert emu.wait_for(lambda e: not e.motors, 6)
    info = _supervisor_info(c)
    assert info & HL_FINISHED and not info & (HL_ACTIVE | HL_DISABLED)
    if emu.now() - emu.last_thrust_s < IS_FLYING_HYSTERESIS_S:  # read within 2 s of the motors stopping
        assert info & IS_FLYING  # supervisor.c: still "flying" for 2 s after the thrust went
    assert emu.wait_for(lambda e: e.now() - e.last_thrust_s >= IS_FLYING_HYSTERESIS_S, 4)
    assert not _supervisor_info(c) & IS_FLYING
    c.send(crtp.SETPOINT_HL, 0, struct.pack("<BBff?f", crtp.HL_TAKEOFF_2, 0, 0.6, 0.0, False, 1.5))
    assert emu.wait_for(lambda e: e.mode == "hl" and e.motors, 2)
    c.position(*emu.world.pos[0])  # a low-level setpoint takes over: the planner stops
    assert emu.wait_for(lambda e: e.mode == "low", 2)
    assert not _supervisor_info(c) & HL_ACTIVE
    c.close()


def test_a_disarm_in_flight_locks_the_drone(emu):
    c = Client(emu)
    c.arm()
    c.position(-0.8, 0.0, 0.5)
    assert emu.wait_for(lambda e: e.world.pos[0, 2] > 0.2, 10)
    c.send(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND, bytes([crtp.SUP_ARM, 0]))
    assert emu.wait_for(lambda e: not e.motors and e.locked, 2)
    assert "SUP: locked (disarmed in flight), reboot required" in emu.console
    c.close()


def test_the_emergency_stop_watchdog_locks_the_drone_a_second_after_its_last_notification(emu):
    c = Client(emu)
    c.send(crtp.LOCALIZATION, crtp.LOC_CH_GENERIC, bytes([crtp.LOC_EMERGENCY_STOP_WATCHDOG]))
    assert emu.wait_for(lambda e: e.estop_watchdog_s is not None, 2)
    t_notified = emu.estop_watchdog_s
    assert emu.wait_for(lambda e: e.locked, 3)
    t_locked = next(t for t, what in emu.events if what.startswith("SUP: locked (emergency stop watchdog"))
    assert 1.0 <= t_locked - t_notified < 1.0 + 2 / EMULATOR_HZ
    c.close()


@pytest.mark.slow
def test_high_level_flight_flies_on_when_its_client_vanishes(emu):
    c = Client(emu)
    c.arm()
    c.send(crtp.SETPOINT_HL, 0, struct.pack("<BBff?f", crtp.HL_TAKEOFF_2, 0, 0.8, 0.0, False, 1.0))
    assert emu.wait_for(lambda e: e.world.pos[0, 2] > 0.3, 10)
    c.close()  # the client exits mid-take-off without a word
    assert emu.wait_for(lambda e: e.link_lost, 1)
    t_lost = emu.now()
    # the take-off finishes and the drone hovers well past the watchdog's 2 s, as the firmware's planner keeps it
    assert emu.wait_for(lambda e: e.now() - t_lost > CUT_AFTER_S + 1.0, 5)
    assert emu.motors and abs(emu.world.pos[0, 2] - 0.8) < 0.1
    assert "HL: client vanished, the high-level commander keeps flying" in emu.console
    assert not any(line.startswith("CMDR: motors off") for line in emu.console)


@pytest.mark.slow
def test_a_silent_high_level_client_keeps_flying(emu):
    c = Client(emu)
    c.arm()
    c.send(crtp.SETPOINT_HL, 0, struct.pack("<BBff?f", crtp.HL_TAKEOFF_2, 0, 0.8, 0.0, False, 1.0))
    t0 = emu.now()
    assert emu.wait_for(lambda e: e.now() - t0 > 3.0, 5)  # a client sleeping through a trajectory, as the examples do
    assert emu.motors and emu.world.pos[0, 2] > 0.7
    c.close()


@pytest.mark.slow
def test_one_active_link_a_second_client_gets_no_answer(emu):
    a, b = Client(emu), Client(emu)
    a.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"a")
    assert a.expect(crtp.LINKCTRL, crtp.LINK_ECHO) == b"a"
    a.send(crtp.LOGGING, crtp.LOG_CH_SETTINGS, bytes([crtp.LOG_CREATE_BLOCK_V2, 1, toc.LOG_FLOAT, 0, 0]))
    a.send(crtp.LOGGING, crtp.LOG_CH_SETTINGS, bytes([crtp.LOG_START, 1, 1]))
    b.sock.settimeout(0.3)
    b.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"b")
    with pytest.raises(TimeoutError):
        b.expect(crtp.LINKCTRL, crtp.LINK_ECHO)
    # b's datagram waited for the link while a, alive and logging, kept it; then it counts as foreign
    assert emu.wait_for(lambda e: e.counters.foreign >= 1, NEWCOMER_WAIT_S + 1)
    n0 = emu.counters.sent
    assert emu.wait_for(lambda e: e.counters.sent > n0 + 50, 3)
    got = [crtp.parse(a.sock.recv(64)) for _ in range(50)]  # the logging client still gets its stream
    assert sum(1 for p in got if p and p.port == crtp.LOGGING) > 40
    a.close()
    assert emu.wait_for(lambda e: e.peer is None, 1)  # a's port closed: the link is free
    b.sock.settimeout(2.0)
    b.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"b")
    assert b.expect(crtp.LINKCTRL, crtp.LINK_ECHO) == b"b"
    b.close()


@pytest.mark.slow
def test_a_motors_off_drone_on_the_floor_is_not_shoved_by_the_moving_pad():
    env = _env("lmpl", tiny_pad=False)
    probe = CrazyflieEmulator(env, port=0)
    pad0, heading, size = probe.world.pad.pos[0].copy(), probe.world.pad.heading[0], env.pad.size_m
    probe.sock.close()
    ahead = pad0[:2] + (size / 2 + 0.05) * np.array([math.cos(heading), math.sin(heading)])
    with CrazyflieEmulator(env, port=0, drone_start_m=tuple(ahead)) as e:
        with e.changed:  # between ticks: mid-step the kernel has the pad's push in pos, before the emulator undoes it
            start = e.world.pos[0].copy()
        assert e.wait_for(lambda em: np.linalg.norm(em.world.pad.pos[0, :2] - pad0[:2]) > 0.3, 10)
        with e.changed:
            assert np.allclose(e.world.pos[0], start) and e.world.tilt_rad[0] < 1e-6


# ---------------------------------------------------------------------- through cflib
@pytest.fixture
def scf(emu):
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    cflib.crtp.init_drivers()
    with SyncCrazyflie(emu.uri, cf=Crazyflie(rw_cache=None)) as s:
        yield s


LOG_TYPES = ["uint8_t", "uint16_t", "uint32_t", "int8_t", "int16_t", "int32_t", "float", "FP16"]


@pytest.mark.slow
def test_every_log_type_cflib_offers(emu, scf, monkeypatch):
    from cflib.crazyflie.log import LogConfig
    from cflib.crazyflie.syncLogger import SyncLogger

    from tornadodrone.link import emulator

    monkeypatch.setattr(emulator, "VBAT_NOISE_V", 0.0)  # a steady 4.1 V, so that each type's conversion shows

    got = {}
    for t in LOG_TYPES:
        conf = LogConfig(t, 10)
        conf.add_variable("pm.vbatMV", t)  # 4100 mV: saturates the small types as the firmware's casts would not
        conf.add_variable("pm.vbat", t)
        with SyncLogger(scf, conf) as logger:
            got[t] = next(iter(logger))[1]
    assert got["float"]["pm.vbat"] == pytest.approx(4.1, abs=1e-6)
    assert got["FP16"]["pm.vbat"] == pytest.approx(4.1, abs=4e-3)
    assert got["uint16_t"]["pm.vbatMV"] == 4100 and got["int32_t"]["pm.vbatMV"] == 4100
    assert got["uint8_t"]["pm.vbat"] == 4 and got["int16_t"]["pm.vbat"] == 4


@pytest.mark.slow
def test_firmware_names_are_in_the_tocs(scf):
    log_toc, param_toc = scf.cf.log.toc.toc, scf.cf.param.toc.toc
    for group in ("stateEstimate", "stabilizer", "pm", "kalman", "ctrltarget", "motor", "supervisor", "locSrv"):
        assert group in log_toc, group
    for group, name in [("pid_attitude", "roll_kp"), ("posCtlPid", "xKp"), ("kalman", "resetEstimation"),
                        ("kalman", "initialX"), ("deck", "bcFlow2"), ("led", "bitmask"), ("commander", "enHighLevel"),
                        ("locSrv", "extQuatStdDev")]:  # fmt: skip
        assert name in param_toc[group], (group, name)
    assert param_toc["pid_attitude"]["roll_kp"].is_persistent()
    assert scf.cf.log.toc.toc["motor"]["m1"].ctype == "uint32_t"


@pytest.mark.slow
def test_link_echo_and_memory_count(scf):
    from cflib.crazyflie.mem import MemoryElement

    assert len(scf.cf.mem.get_mems(MemoryElement.TYPE_TRAJ)) == 1
    got = threading.Event()
    from cflib.crtp.crtpstack import CRTPPacket

    scf.cf.add_port_callback(crtp.LINKCTRL, lambda pk: got.set() if pk.channel == 0 and pk.data == b"ping" else None)
    pk = CRTPPacket()
    pk.set_header(crtp.LINKCTRL, crtp.LINK_ECHO)
    pk.data = b"ping"
    scf.cf.send_packet(pk)
    assert got.wait(2)


@pytest.mark.slow
def test_high_level_go_to_relative_and_absolute(emu, scf):
    hl = scf.cf.high_level_commander
    scf.cf.supervisor.send_arming_request(True)
    assert emu.wait_for(lambda e: e.armed, 2)
    hl.takeoff(0.6, 1.0)
    assert emu.wait_for(lambda e: abs(e.world.pos[0, 2] - 0.6) < 0.05 and e.hl_plan is None, 6)
    hl.go_to(0.5, 0.0, 0.0, 0.0, 1.5, relative=True)
    assert emu.wait_for(lambda e: np.linalg.norm(e.world.pos[0] - [-0.3, 0, 0.6]) < 0.05, 6)
    hl.go_to(0.2, 0.4, 0.9, 0.0, 1.5)
    assert emu.wait_for(lambda e: np.linalg.norm(e.world.pos[0] - [0.2, 0.4, 0.9]) < 0.05, 6)
    hl.go_to(0.2, 0.0, 0.9, 0.0, 1.5, linear=True)  # a straight line at constant speed
    assert emu.wait_for(lambda e: e.hl_plan is not None and e.hl_plan.linear, 2)
    plan = emu.hl_plan
    quarter, _, _ = fc.plan_point(plan, plan.t0_s + plan.duration_s / 4)
    assert np.allclose(quarter, plan.start + (plan.end - plan.start) / 4)  # a smooth step would be at 0.1 of the way
    assert emu.wait_for(lambda e: np.linalg.norm(e.world.pos[0] - [0.2, 0.0, 0.9]) < 0.05, 6)
    hl.land(0.0, 1.5)
    assert emu.wait_for(lambda e: not e.motors, 6), (emu.world.pos[0], emu.target, emu.hl_plan, emu.mode)


@pytest.mark.slow
def test_high_level_commands_wait_for_a_notify_setpoint_stop_after_low_level_setpoints(emu, scf):
    """commander.c: a low-level setpoint outranks the high-level commander until the priority is relaxed."""
    scf.cf.supervisor.send_arming_request(True)
    assert emu.wait_for(lambda e: e.armed, 2)
    scf.cf.commander.send_stop_setpoint()  # a low-level setpoint, as programs send first to be safe
    hl = scf.cf.high_level_commander
    hl.takeoff(0.5, 1.0)
    assert emu.wait_for(lambda e: any("HL: ignored" in line for line in e.console), 2)
    assert not emu.motors and emu.hl_plan is None
    scf.cf.commander.send_notify_setpoint_stop()
    hl.takeoff(0.5, 1.0)
    assert emu.wait_for(lambda e: abs(e.world.pos[0, 2] - 0.5) < 0.05 and e.hl_plan is None, 6)
    hl.land(0.0, 1.0)
    assert emu.wait_for(lambda e: not e.motors, 6)


@pytest.mark.slow
def test_a_new_session_starts_with_the_high_level_commander_free(emu):
    """cflib's close_link sends a zero rpyt setpoint last; the next program's high-level commands still fly."""
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    cflib.crtp.init_drivers()
    with SyncCrazyflie(emu.uri, cf=Crazyflie(rw_cache=None)) as first:
        first.cf.commander.send_stop_setpoint()
    assert emu.wait_for(lambda e: e.low_level_priority, 2)
    with SyncCrazyflie(emu.uri, cf=Crazyflie(rw_cache=None)) as second:
        second.cf.supervisor.send_arming_request(True)
        assert emu.wait_for(lambda e: e.armed, 2)
        second.cf.high_level_commander.takeoff(0.5, 1.0)
        assert emu.wait_for(lambda e: abs(e.world.pos[0, 2] - 0.5) < 0.05, 6)
        second.cf.high_level_commander.land(0.0, 1.0)
        assert emu.wait_for(lambda e: not e.motors, 6)
    assert not any("HL: ignored" in line for line in emu.console)


@pytest.mark.slow
def test_a_compressed_trajectory_then_a_spiral_fly(emu, scf):
    from cflib.crazyflie.mem import CompressedSegment, CompressedStart, MemoryElement

    mem = scf.cf.mem.get_mems(MemoryElement.TYPE_TRAJ)[0]
    # from the start, 0.6 m along x in a straight line, then a cubic Bezier 0.4 m along y, both 1.5 s
    mem.trajectory = [CompressedStart(0.0, 0.0, 0.0, 0.0), CompressedSegment(1.5, [0.6], [], [], []),
                      CompressedSegment(1.5, [0.6, 0.6, 0.6], [0.1, 0.3, 0.4], [], [])]  # fmt: skip
    assert mem.write_data_sync()
    hl = scf.cf.high_level_commander
    hl.define_trajectory(2, 0, len(mem.trajectory), type=crtp.TRAJ_TYPE_POLY4D_COMPRESSED)
    assert emu.wait_for(lambda e: 2 in e.trajectories, 2)
    assert np.allclose(emu.trajectories[2].durations_s, [1.5, 1.5])
    scf.cf.supervisor.send_arming_request(True)
    assert emu.wait_for(lambda e: e.armed, 2)
    hl.takeoff(0.5, 1.0)
    assert emu.wait_for(lambda e: abs(e.world.pos[0, 2] - 0.5) < 0.05 and e.hl_plan is None, 6)
    hl.start_trajectory(2, 1.0, relative_position=True)
    end = np.array([START[0] + 0.6, START[1] + 0.4, 0.5])
    assert emu.wait_for(lambda e: e.hl_traj is None and np.linalg.norm(e.world.pos[0] - end) < 0.05, 8)
    hl.spiral(math.pi / 2, 0.3, 0.3, 0.0, 0.0)  # no duration: refused, said on the console
    assert emu.wait_for(lambda e: any("spiral not started" in line for line in e.console), 2)
    hl.spiral(math.pi / 2, 0.3, 0.3, 0.2, 2.0)  # a quarter turn to the left about a centre 0.3 m to the left, 0.2 m up
    assert emu.wait_for(lambda e: e.hl_traj is not None, 2)
    assert emu.wait_for(lambda e: e.hl_traj is None and np.linalg.norm(e.world.pos[0] - (end + [0.3, 0.3, 0.2])) < 0.05,
                        8), (emu.world.pos[0], end)  # fmt: skip
    assert abs(emu.target_yaw_rad - math.pi / 2) < 1e-3


@pytest.mark.slow
def test_velocity_and_hover_setpoints_move_the_drone(emu, scf):
    cmd = scf.cf.commander
    scf.cf.supervisor.send_arming_request(True)
    assert emu.wait_for(lambda e: e.armed, 2)
    for _ in range(300):  # hover at 0.5 m, drifting +x at 0.3 m/s in the body frame
        cmd.send_hover_setpoint(0.3, 0.0, 0.0, 0.5)
        if emu.wait_for(lambda e: e.world.pos[0, 0] > START[0] + 0.3, 0.02):
            break
    assert emu.world.pos[0, 0] > START[0] + 0.3 and abs(emu.world.pos[0, 2] - 0.5) < 0.1
    x0 = emu.target[0]  # where the hover setpoints left the target: the drone settles there
    for _ in range(300):
        cmd.send_velocity_world_setpoint(0.0, 0.0, 0.3, 0.0)
        if emu.wait_for(lambda e: e.world.pos[0, 2] > 0.8, 0.02):
            break
    assert emu.world.pos[0, 2] > 0.8 and abs(emu.world.pos[0, 0] - x0) < 0.1
    cmd.send_stop_setpoint()
    assert emu.wait_for(lambda e: not e.motors, 1)


@pytest.mark.slow
def test_motion_commanders_turn_left_turns_the_drone_counter_clockwise(emu, scf):
    """MotionCommander.start_turn_left sends a positive yaw rate in hover setpoints (type 10 here)."""
    from cflib.positioning.motion_commander import MotionCommander

    scf.cf.supervisor.send_arming_request(True)
    assert emu.wait_for(lambda e: e.armed, 2)
    with MotionCommander(scf, default_height=0.4) as mc:
        assert emu.wait_for(lambda e: e.world.pos[0, 2] > 0.3, 6)
        mc.start_turn_left(60.0)
        assert emu.wait_for(lambda e: e.world.rpy[0, 2] > math.radians(30.0), 6), emu.world.rpy[0]
        mc.start_turn_right(60.0)
        assert emu.wait_for(lambda e: e.world.rpy[0, 2] < 0.0, 6), emu.world.rpy[0]
        mc.stop()
    assert emu.wait_for(lambda e: not e.motors, 6)


@pytest.mark.slow
def test_rpyt_thrust_below_hover_spins_the_motors_on_the_floor_and_above_it_climbs(emu, scf):
    """What bitcraze's ramp.py and multiramp.py send: thrust 20000-25000 does not lift a Crazyflie."""
    cmd = scf.cf.commander
    cmd.send_setpoint(0.0, 0.0, 0.0, 0)  # unlocks the thrust lock, as those programs do first
    for k in range(1, 101):  # about 1 s of setpoints at 100 Hz
        cmd.send_setpoint(0.0, 0.0, 0.0, 20000 + 50 * k)
        assert emu.wait_for(lambda e, k=k: e.setpoints_received >= k, 2)
        assert emu.motors and emu.world.pos[0, 2] <= FLOOR_REST_Z_M + 0.005, (k, emu.world.pos[0])
    with emu.lock:
        logged = emu._log_values()
    assert logged[toc.log_index("motor", "m1")] == 20000 + 50 * 100  # the motors get the thrust sent
    for _ in range(300):
        cmd.send_setpoint(0.0, 0.0, 0.0, 45000)  # above posCtlPid.thrustBase: up
        if emu.wait_for(lambda e: e.world.pos[0, 2] > 0.2, 0.02):
            break
    assert emu.world.pos[0, 2] > 0.2
    cmd.send_stop_setpoint()
    assert emu.wait_for(lambda e: not e.motors, 1)


def test_the_default_emulator_world_has_a_clear_floor_and_pad_true_is_the_scenarios():
    from tornadodrone.link.emulate import emulator_env, load_emulate_config
    from tornadodrone.profiles import resolve_profile

    shipped = load_emulate_config(resolve_profile("emulator", "flight"), {})
    tile = emulator_env(shipped).pad
    assert not shipped.pad and tile.size_m == tile.top_height_m == 0.02 and tile.motions == ["static"]
    cube = emulator_env(load_emulate_config(resolve_profile("emulator", "flight"), {"pad": True})).pad
    assert cube.size_m == 0.5 and cube.motions == ["linear"]  # LMPL's own pad


# ---------------------------------------------------------------------- param semantics (firmware param_logic.c)
def _by_name(c, group, name, type_id, value_bytes):
    head = bytes([crtp.MISC_SETBYNAME]) + group.encode() + b"\0" + name.encode() + b"\0"
    c.send(crtp.PARAM, crtp.PARAM_CH_MISC, head + bytes([type_id]) + value_bytes)
    return c.expect(crtp.PARAM, crtp.PARAM_CH_MISC, head)[len(head):]


def test_set_by_name_answers_each_error_as_the_firmware(emu):
    c = Client(emu)
    assert _by_name(c, "pid_rate", "roll_kp", toc.P_FLOAT, struct.pack("<f", 200.0)) == bytes([0])
    assert emu.params[toc.param_index("pid_rate", "roll_kp")] == 200.0
    assert _by_name(c, "pid_rate", "nope", toc.P_FLOAT, struct.pack("<f", 1.0)) == bytes([2])  # ENOENT
    assert _by_name(c, "pid_rate", "roll_kp", toc.P_UINT8, b"\x05") == bytes([22])  # EINVAL: wrong type
    assert _by_name(c, "deck", "bcFlow2", toc.P_UINT8, b"\x01") == bytes([13])  # EACCES: read-only
    assert emu.params[toc.param_index("pid_rate", "roll_kp")] == 200.0
    assert emu.params[toc.param_index("deck", "bcFlow2")] == 0
    c.close()


def test_unknown_param_index_gets_enoent_and_a_read_only_write_no_reply(emu):
    c = Client(emu)
    c.send(crtp.PARAM, crtp.PARAM_CH_READ, struct.pack("<H", 4000))
    assert c.expect(crtp.PARAM, crtp.PARAM_CH_READ, struct.pack("<H", 4000)) == struct.pack("<HB", 4000, 2)
    ro = toc.param_index("cpu", "flash")
    c.send(crtp.PARAM, crtp.PARAM_CH_WRITE, struct.pack("<HH", ro, 7))
    c.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"after")  # the echo comes back first: the write had no reply
    pk = crtp.parse(c.sock.recv(64))
    while pk.null or pk.port == crtp.CONSOLE:
        pk = crtp.parse(c.sock.recv(64))
    assert (pk.port, pk.data) == (crtp.LINKCTRL, b"after") and emu.params[ro] == 1024
    c.close()


@pytest.mark.slow
def test_gain_params_feed_the_controller(emu):
    c = Client(emu)
    for group in ("pid_attitude", "pid_rate"):
        for name in ("roll_kp", "roll_ki", "roll_kd"):
            assert _by_name(c, group, name, toc.P_FLOAT, struct.pack("<f", 0.0)) == bytes([0])
    assert emu.world.params.ctrl.cf.rate_kp_rp == 0.0 and emu.world.params.ctrl.cf.att_kp_rp == 0.0
    c.arm()
    t0 = emu.now()
    while emu.now() - t0 < 4.0:
        c.position(START[0], START[1], 0.5)
        emu.wait_for(lambda e, n=emu.ticks: e.ticks > n + 2, 1)
    # nothing turns the attitude: the drone holds its height but not its place (the defaults hold it to cm)
    assert abs(emu.world.pos[0, 2] - 0.5) < 0.1
    assert np.linalg.norm(emu.world.pos[0, :2] - START) > 0.2
    c.close()


def test_a_stalled_world_catches_up_with_the_wall_clock(emu):
    assert emu.wait_for(lambda e: e.ticks > 10, 5)
    with emu.lock:  # stall the simulation thread for well under MAX_CATCH_UP_S
        t0, n0 = emu.now(), emu.ticks
        threading.Event().wait(0.15)

    def caught_up(e):
        owed = (e.now() - t0 - e.counters.late_s) * EMULATOR_HZ
        return e.ticks - n0 >= owed - 2

    assert emu.wait_for(caught_up, 2)


def test_a_reboot_through_the_power_switch_unlocks_and_restores_the_power_on_state(emu):
    """The nRF's power commands (cflib PowerSwitch): STM off answers nothing but them; on, it boots afresh."""
    c = Client(emu)
    thrust_base = toc.param_index("posCtlPid", "thrustBase")
    c.send(crtp.PARAM, crtp.PARAM_CH_WRITE, struct.pack("<Hf", thrust_base, 30000.0))  # not stored
    c.expect(crtp.PARAM, crtp.PARAM_CH_WRITE, struct.pack("<H", thrust_base))
    c.send(crtp.SUPERVISOR, crtp.SUP_CH_COMMAND, bytes([crtp.SUP_EMERGENCY_STOP]))
    assert emu.wait_for(lambda e: e.locked, 2)
    c.send(crtp.LINKCTRL, crtp.LINK_BOOTLOADER, bytes([crtp.NRF_POWER, crtp.POWER_STM_OFF]))
    assert emu.wait_for(lambda e: not e.powered, 2) and emu.locked
    c.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"anyone?")  # the STM is off: nothing answers
    c.send(crtp.LINKCTRL, crtp.LINK_BOOTLOADER, bytes([crtp.NRF_POWER, crtp.POWER_STM_ON]))
    assert emu.wait_for(lambda e: e.reboots == 1, 2)
    assert emu.powered and not emu.locked and emu.armed
    assert emu.params[thrust_base] == toc.PARAM_TOC[thrust_base].default
    assert [line for line in emu.console if line.startswith("SYS: ")][-2:] == ["SYS: STM powered down", "SYS: rebooted"]
    c.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"again")
    assert c.expect(crtp.LINKCTRL, crtp.LINK_ECHO) == b"again"  # the echo sent while off never came back
    c.position(-0.8, 0.0, 0.5)
    assert emu.wait_for(lambda e: e.world.pos[0, 2] > 0.2, 10)  # it flies again
    c.close()


def test_a_power_command_from_a_second_client_is_answered_beside_the_held_link(emu):
    """The nRF answers whoever sends a power command: cflib's PowerSwitch opens its own link beside a program's
    (bitcraze's lighthouse_mass_upload reboots each drone so, with its SyncCrazyflie still open)."""
    holder, switch = Client(emu), Client(emu)
    holder.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"mine")
    assert holder.expect(crtp.LINKCTRL, crtp.LINK_ECHO) == b"mine"
    switch.send(crtp.LINKCTRL, crtp.LINK_BOOTLOADER, bytes([crtp.NRF_POWER, crtp.POWER_STM_OFF]))
    assert switch.sock.recv(64) == bytes([crtp.NULL_HEADER])  # the nRF's answer, at once: not after the holder
    assert not emu.powered and emu.peer == holder.sock.getsockname()
    switch.send(crtp.LINKCTRL, crtp.LINK_BOOTLOADER, bytes([crtp.NRF_POWER, crtp.POWER_STM_ON]))
    assert switch.sock.recv(64) == bytes([crtp.NULL_HEADER])
    assert emu.wait_for(lambda e: e.powered and e.reboots == 1, 2)
    switch.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"theirs")  # anything else of the newcomer waits for the link
    holder.send(crtp.LINKCTRL, crtp.LINK_ECHO, b"still mine")
    assert holder.expect(crtp.LINKCTRL, crtp.LINK_ECHO) == b"still mine"
    holder.close(), switch.close()


def _bitfield(supervisor) -> int:
    """cflib's supervisor bitfield; cflib waits 0.2 s for it and reads no answer as 0, so ask until one comes."""
    for _ in range(10):
        bits = supervisor.read_bitfield()
        if bits:
            return bits
    return 0


@pytest.mark.slow
def test_cflibs_power_switch_reboots_a_drone_an_emergency_stop_locked(emu):
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    cflib.crtp.init_drivers()
    with SyncCrazyflie(emu.uri, cf=Crazyflie(rw_cache=None)) as scf:
        cf = scf.cf
        cf.high_level_commander.takeoff(0.5, 1.0)
        assert emu.wait_for(lambda e: e.world.pos[0, 2] > 0.3, 6)
        cf.supervisor.send_emergency_stop()
        assert emu.wait_for(lambda e: e.locked and not e.motors, 2)
        # cflib reads it locked, not armed, unable to fly (bit 9, the take-off's time up, depends on when)
        assert _bitfield(cf.supervisor) & ~HL_FINISHED == 0b0100_0100
        n = emu.counters.packets
        cf.high_level_commander.takeoff(0.5, 1.0)
        assert emu.wait_for(lambda e: e.counters.packets > n, 2) and not emu.motors  # locked: no take-off
    assert emu.wait_for(lambda e: e.peer is None, 5)  # the program's link has gone
    power_switch.reboot(emu)
    assert not emu.locked
    assert emu.wait_for(lambda e: e.peer is None, 5)
    with SyncCrazyflie(emu.uri, cf=Crazyflie(rw_cache=None)) as scf:
        assert _bitfield(scf.cf.supervisor) == 0b10_0000_1110  # armed again (auto-arm), able to fly, not locked
        scf.cf.high_level_commander.takeoff(0.5, 1.0)
        assert emu.wait_for(lambda e: e.world.pos[0, 2] > 0.3, 6)
        scf.cf.high_level_commander.land(0.0, 1.0)
        assert emu.wait_for(lambda e: not e.motors, 6)
