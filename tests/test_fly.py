"""Dry-run flights through unmodified cflib over UDP to the Crazyflie emulator, and each safety fault.

Tests synchronise on events (the flight's printed event lines, the run folder), never on sleeps.
"""

import json
import os
import queue
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tornadodrone.cli import app
from tornadodrone.errors import BadInputError, ExitCode
from tornadodrone.link import crtp, dryrun
from tornadodrone.link.emulator import CrazyflieEmulator
from tornadodrone.link.flight import FlightError, fly_profile
from tornadodrone.policy import BUNDLED_POLICY, Agent, MlpActor
from tornadodrone.profiles import load_profile, parse_profile, resolve_profile

ROOT = Path(__file__).resolve().parents[1]
DRY_RUN = ROOT / "profiles" / "flight" / "dry-run.yaml"
pytestmark = pytest.mark.slow
READY_TIMEOUT_S = 120.0  # generous: the machine is shared; the flight prints "agent takes over" when airborne


def profile(scenario="spl", flight=None, safety=None, faults=None, emulator=None):
    base = load_profile(DRY_RUN)
    f = base.flight
    emulator = f.emulator.model_copy(update={"scenario": scenario, **(emulator or {}),
                                             "faults": f.emulator.faults.model_copy(update=faults or {})})  # fmt: skip
    new = f.model_copy(update={"uri": f"udp://127.0.0.1:{dryrun.free_port()}", "emulator": emulator,
                               "safety": f.safety.model_copy(update=safety or {}), **(flight or {})})  # fmt: skip
    return base.model_copy(update={"flight": new})


def summary(out: Path) -> dict:
    return json.loads((out / "flight" / "summary.json").read_text())


def events(log) -> list[str]:
    return [what for _, what in log.events]


@pytest.fixture(scope="module")
def actor():
    return Agent.load(BUNDLED_POLICY)


class RecordingEmulator(CrazyflieEmulator):
    """The emulator, keeping every CRTP packet it handles (to inspect what the flight sent)."""

    made: list["RecordingEmulator"] = []

    def __init__(self, *args, **kw) -> None:
        self.packets: list[tuple[int, int, bytes]] = []
        super().__init__(*args, **kw)
        RecordingEmulator.made.append(self)

    def _handle(self, pk: crtp.Packet) -> None:
        if not pk.null:
            self.packets.append((pk.port, pk.channel, bytes(pk.data)))
        super()._handle(pk)

    def position_setpoints(self) -> np.ndarray:
        """(n, 3) [m] every generic-commander position setpoint received."""
        rows = [struct.unpack("<3f", d[1:13]) for port, ch, d in self.packets
                if port == crtp.COMMANDER_GENERIC and ch == 0 and d[:1] == bytes([crtp.SETPOINT_POSITION])]  # fmt: skip
        return np.array(rows, float).reshape(-1, 3)

    def arming_requests(self) -> int:
        arm = (crtp.SUPERVISOR, crtp.SUP_CH_COMMAND, crtp.SUP_ARM)
        return sum(1 for port, ch, d in self.packets if (port, ch, d[:1][0] if d else -1) == arm)


@pytest.fixture
def recording(monkeypatch):
    RecordingEmulator.made = []
    monkeypatch.setattr(dryrun, "CrazyflieEmulator", RecordingEmulator)
    return RecordingEmulator.made


@pytest.mark.parametrize("scenario", ["spl", "lmpl"])
def test_dry_run_lands_on_static_and_moving_pad(actor, tmp_path, scenario):
    log = fly_profile(profile(scenario), actor, tmp_path)
    assert log.exit_code is ExitCode.OK, log.events
    assert log.outcome == "success" and log.touchdown["offset_cm"] < 25
    s = summary(tmp_path)  # the loop's rate is a wall-clock figure: benchmarks/bench_fly.py; exact on a fake clock
    assert s["successes"] == 1 and s["exit_code"] == 0
    assert json.loads((tmp_path / "run.json").read_text())["seed"] == 3  # the dry-run world's seed (the profile's)
    assert log.setpoint_rate_hz() > 0 and s["setpoint_rate_hz"] == pytest.approx(log.setpoint_rate_hz())
    traces = np.load(tmp_path / "flight" / "traces.npz")
    assert traces["drone_pos"].shape[0] == len(log.steps) > 10
    assert "armed" in events(log) and "agent takes over" in events(log)
    from tornadodrone.report.build import build_report

    steps = []
    report = build_report([tmp_path], tmp_path / "report", on_progress=lambda *a: steps.append(a))  # a run folder
    assert "| FLIGHT | 100.0 |" in report.read_text()
    assert steps and steps[-1][0] == steps[-1][1] and [d for d, _, _ in steps] == list(range(1, len(steps) + 1))
    # ... and a flight log in the NanoBench layout, as `tornado calibrate` reads real flights
    import pandas as pd

    from tornadodrone.calibration.flightlog import COLUMNS

    flown = pd.read_csv(tmp_path / "flight" / "flight_log.csv")
    assert set(COLUMNS) <= set(flown.columns) and len(flown) == len(log.steps)
    assert np.isfinite(flown[list(COLUMNS)].to_numpy()).all()
    assert flown[["px", "py", "pz"]].to_numpy() == pytest.approx(traces["drone_pos"][:, 0], abs=1e-6)
    assert (flown["motor_motor_m1"] > 0).any() and (flown["pwr_pm_vbat"] < 4.2).all()


def test_a_dry_run_flies_a_changed_law_and_its_log_says_so(tmp_path):
    """`tornado fly --zero-residual --guidance ...` flies the law as `tornado eval` would, and records it."""
    out, prof = tmp_path / "fly", tmp_path / "dry-run.yaml"
    prof.write_text(DRY_RUN.read_text().replace("19850", str(dryrun.free_port())))  # beside other tests' flights
    args = ["--profile", str(prof), "--out", str(out), "--scenario", "spl", "--zero-residual",
            "--guidance", "feedback_gain=1", "--guidance", "feedback_damping_s=0.5"]  # fmt: skip
    result = cli(*args)
    assert result.exit_code == 0, result.output
    meta = json.loads((out / "run.json").read_text())
    assert meta["zero_residual"] is True
    assert meta["guidance_changes"] == {"feedback_gain": 1.0, "feedback_damping_s": 0.5}
    config = meta["controller_config"]
    assert config["zero_residual"] is True and config["guidance"]["feedback_gain"] == 1.0
    assert config["guidance"]["lookahead_s"] == Agent.load(BUNDLED_POLICY).guidance.lookahead_s  # the rest as trained
    from tornadodrone.report.runs import load_run

    assert load_run(out).flown == "agent law alone with feedback_gain=1.0, feedback_damping_s=0.5"


def test_silent_link_aborts(actor, tmp_path):
    log = fly_profile(profile(faults={"silent_after_s": 3.5}), actor, tmp_path)
    assert log.exit_code is ExitCode.LINK_LOST and log.reason.startswith("radio link silent for")
    assert int(log.reason.split()[-2]) > 300  # the supervisor's reaction time is tested on a fake clock
    assert summary(tmp_path)["exit_code"] == ExitCode.LINK_LOST


def test_unreachable_crazyflie_fails_at_the_connect_deadline(actor, tmp_path):
    prof = profile(faults={"close_after_s": 0.0}, safety={"connect_timeout_s": 1.5})
    with pytest.raises(FlightError) as exc:
        fly_profile(prof, actor, tmp_path)
    assert exc.value.exit_code is ExitCode.CONNECT
    assert "no Crazyflie answered within 1.5 s" in str(exc.value) and "\n" not in str(exc.value)
    assert summary(tmp_path)["exit_code"] == ExitCode.CONNECT  # the log is written on this path too
    from tornadodrone.report.build import build_report

    report = build_report([tmp_path], tmp_path.parent / f"{tmp_path.name}-report")  # a run with no traced step
    assert "FLIGHT: no animation, its episode has no traced steps" in report.read_text()


def test_low_battery_refuses_to_fly(actor, tmp_path):
    with pytest.raises(FlightError) as exc:
        fly_profile(profile(faults={"low_battery": True}), actor, tmp_path)
    assert exc.value.exit_code is ExitCode.BATTERY and "below 3.70 V" in str(exc.value)
    # the emulator's 3.6 V with pm.vbat's white noise (6 mV): which sample the check reads depends on timing
    assert abs(float(re.search(r"battery (\d+\.\d+) V", str(exc.value)).group(1)) - 3.6) <= 0.03
    assert "armed" not in [w for _, w in summary(tmp_path)["events"]]


def test_mocap_dropout_holds_then_lands(actor, tmp_path):
    log = fly_profile(profile(faults={"mocap_pause_after_s": 3.5}), actor, tmp_path)
    assert log.exit_code is ExitCode.MOCAP_LOST
    t_hold = next(t for t, w in log.events if w.startswith("hold"))
    t_land = next(t for t, w in log.events if w.startswith("land"))
    assert t_land - t_hold >= 0.5 - 1e-3  # hold_before_land_s at least (exactly: tests/test_supervisor.py)
    assert events(log)[-1] == "landed, motors off"


def test_a_failure_of_ours_in_the_air_lands_before_it_propagates(actor, tmp_path, monkeypatch):
    from tornadodrone.link import flight

    calls = []
    real = flight.Flight._agent_step

    def failing(self, *args):
        calls.append(1)
        if len(calls) == 10:
            raise RuntimeError("a bug in the loop")
        return real(self, *args)

    monkeypatch.setattr(flight.Flight, "_agent_step", failing)
    with pytest.raises(RuntimeError, match="a bug in the loop"):
        fly_profile(profile(), actor, tmp_path)
    whats = [w for _, w in summary(tmp_path)["events"]]  # the run folder is written on this path too
    assert whats[-2].startswith("land: internal error (RuntimeError: a bug in the loop)")
    assert whats[-1] == "landed, motors off"


def test_an_out_folder_another_flight_writes_or_with_a_flight_file_is_refused_before_take_off(tmp_path):
    import fcntl

    from tornadodrone.link.flight_log import check_writable
    from tornadodrone.outdir import LOCK

    busy = tmp_path / "busy"
    busy.mkdir()
    with open(busy / LOCK, "w") as held:  # another tornado command holds it
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(BadInputError, match="another tornado command"):
            check_writable(busy)
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "flight").write_text("my notes")
    with pytest.raises(BadInputError, match="notes/flight is in the way of the flight log"):
        check_writable(notes)
    assert (notes / "flight").read_text() == "my notes"


def test_a_stdout_and_a_disk_that_fail_change_nothing_of_the_flight_and_the_error_says_how_it_ended(
        actor, tmp_path, monkeypatch):  # fmt: skip
    """`tornado fly | head -3`: the reader leaves while the drone flies; the echo stops and the flight lands on.
    Its log then cannot be written (a full disk): the one error names the file and says how the flight ended."""
    import errno

    from tornadodrone.link import flight

    seen = []

    def echo(t_s, what):
        seen.append(what)
        if what == "agent takes over":
            raise BrokenPipeError(32, "Broken pipe")

    def full_disk(log, folder, *args):
        raise OSError(errno.ENOSPC, "No space left on device", str(folder / "flight" / "traces.npz"))

    monkeypatch.setattr(flight, "write_flight_run", full_disk)
    with pytest.raises(OSError) as exc:
        fly_profile(profile(), actor, tmp_path, on_event=echo)
    assert seen[-1] == "agent takes over"  # echoed no further, and flown on to the pad:
    assert exc.value.errno == errno.ENOSPC and exc.value.filename.endswith("traces.npz")
    assert "the flight ended success" in exc.value.strerror and "exit 0" in exc.value.strerror


def test_a_signal_before_the_flights_handlers_is_recorded_as_an_interruption(actor, tmp_path, monkeypatch):
    from tornadodrone.link import flight

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt  # as the CLI's handler raises it for a SIGTERM before take-off

    monkeypatch.setattr(flight, "fly", interrupted)
    with pytest.raises(KeyboardInterrupt):
        fly_profile(profile(), actor, tmp_path)
    s = summary(tmp_path)
    assert s["exit_code"] == ExitCode.INTERRUPTED and s["reason"] == "interrupted before take-off"


def test_geofence_breach_lands(actor, tmp_path):
    # the drone takes off at x = -0.8 m inside the fence; the pad (within 0.5 m of the origin) is outside it
    log = fly_profile(profile(flight={"arena_max_m": (-0.7, 2.5, 2.5)}), actor, tmp_path)
    assert log.exit_code is ExitCode.GEOFENCE and "geofence" in log.reason
    assert events(log)[-1] == "landed, motors off"


def test_tilt_limit_stops_motors(actor, tmp_path):
    log = fly_profile(profile("lmpl", safety={"tilt_limit_deg": 1.0}), actor, tmp_path)
    assert log.exit_code is ExitCode.TILT and log.outcome == "crash"
    assert any(w.startswith("motors stopped: tilt") for w in events(log))


def with_actor(agent: Agent, weights=None, meta=None) -> Agent:
    """``agent`` with other weights or metadata, read back through :meth:`Agent.from_actor`."""
    net = agent.actor
    weights = weights or [(wt.T.copy(), b.copy()) for wt, b in net.weights]
    return Agent.from_actor(MlpActor(weights, {**net.meta, **(meta or {})}), "test-actor")


def nan_actor(agent: Agent) -> Agent:
    """The bundled agent with a NaN output bias: every action NaN (weights that overflowed)."""
    weights = [(wt.T.copy(), b.copy()) for wt, b in agent.actor.weights]
    weights[-1][1][:] = np.nan
    return with_actor(agent, weights)


def test_nan_action_lands_and_no_non_finite_setpoint_reaches_the_crazyflie(actor, tmp_path, recording):
    log = fly_profile(profile(), nan_actor(actor), tmp_path)
    assert log.exit_code is ExitCode.FLIGHT_ENDED and "non-finite" in log.reason
    assert events(log)[-1] == "landed, motors off"
    (emu,) = recording
    assert emu.arming_requests() == 1
    assert np.all(np.isfinite(emu.position_setpoints()))  # none, or only finite ones


def test_start_outside_the_fence_never_arms(actor, tmp_path, recording):
    prof = profile(flight={"arena_min_m": (-0.5, -2.5, -0.1)})  # the drone sits at x = -0.8
    with pytest.raises(FlightError) as exc:
        fly_profile(prof, actor, tmp_path)
    assert exc.value.exit_code is ExitCode.GEOFENCE and "not armed" in str(exc.value)
    (emu,) = recording
    # A Crazyflie 2.x arms itself at power-on (the emulator too); the flight neither arms nor sends a setpoint.
    assert emu.arming_requests() == 0 and len(emu.position_setpoints()) == 0 and not emu.motors
    assert summary(tmp_path)["exit_code"] == ExitCode.GEOFENCE


class LockedEmulator(RecordingEmulator):
    """A Crazyflie an earlier program emergency-stopped: its supervisor keeps it locked until a reboot."""

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self._lock("emergency stop")


def test_a_locked_crazyflie_is_refused_before_arming_and_the_log_is_written(actor, tmp_path, recording, monkeypatch):
    monkeypatch.setattr(dryrun, "CrazyflieEmulator", LockedEmulator)
    with pytest.raises(FlightError) as exc:
        fly_profile(profile(), actor, tmp_path)
    assert exc.value.exit_code is ExitCode.EMERGENCY_STOP
    assert "the Crazyflie is locked" in str(exc.value) and "restart it" in str(exc.value)
    assert "\n" not in str(exc.value)
    assert len(recording) == 1 and recording[0].arming_requests() == 0
    assert summary(tmp_path)["exit_code"] == ExitCode.EMERGENCY_STOP


def test_port_in_use_is_exit_3_and_the_log_is_written(actor, tmp_path):
    prof = profile()
    port = int(prof.flight.uri.rsplit(":", 1)[1])
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", port))
        with pytest.raises(FlightError) as exc:
            fly_profile(prof, actor, tmp_path)
    assert exc.value.exit_code is ExitCode.CONNECT and "port in use" in str(exc.value)
    assert summary(tmp_path)["exit_code"] == ExitCode.CONNECT


@pytest.mark.parametrize(("flight", "message"), [
    ({"arena_min_m": (1.0, -2.5, -0.1), "arena_max_m": (-1.0, 2.5, 2.5)}, "must be below flight.arena_max_m"),
    ({"arena_max_m": (2.5, 2.5, 1.0)}, "start_height_m 1.2 is outside the fence"),
    ({"uri": "udp://127.0.0.1:notaport"}, "not udp://host:port"),
    ({"uri": "udp://127.0.0.1:99999"}, "not udp://host:port"),
    ({"uri": "tcp://127.0.0.1:19850"}, "unknown scheme"),
    ({"uri": "udp://[::1]:19850"}, "an IPv6 address; cflib's UDP link is IPv4"),
])  # fmt: skip
def test_bad_flight_config_is_refused_before_anything_starts(actor, tmp_path, recording, flight, message):
    with pytest.raises(BadInputError, match=message) as exc:
        fly_profile(profile(flight=flight), actor, tmp_path)
    assert exc.value.exit_code is ExitCode.BAD_INPUT and recording == []  # no emulator was started


def test_unknown_host_is_exit_3_before_anything_starts(actor, tmp_path, recording):
    with pytest.raises(FlightError, match="unknown host") as exc:
        fly_profile(profile(flight={"uri": "udp://no-such-host.invalid:19850"}), actor, tmp_path)
    assert exc.value.exit_code is ExitCode.CONNECT and recording == []


def test_actor_metadata_that_cannot_fly_is_refused(actor, tmp_path, recording):
    for meta, message in [({"action_scale_m": "nan"}, "action_scale_m"), ({"policy_hz": "0"}, "policy_hz"),
                          ({"profile": "env: [unclosed"}, "profile"), ({"action_scale_m": "2.0"}, "above 1.0 m")]:
        with pytest.raises(BadInputError, match=message):  # at load (Agent) or before connecting (the flight)
            fly_profile(profile(), with_actor(actor, meta=meta), tmp_path / meta_key(meta))  # a log never overwritten
    assert recording == []


def meta_key(meta: dict) -> str:
    return "-".join(f"{k}={v}" for k, v in meta.items()).replace("/", "_").replace(" ", "_")[:40]


def cli(*args: str):
    return CliRunner().invoke(app, ["fly", *args])


def test_cli_bad_inputs_are_one_line_without_traceback(tmp_path):
    (tmp_path / "file").write_text("x")
    text = DRY_RUN.read_text()
    cases = [
        (["--out", str(tmp_path / "file" / "run")], ExitCode.BAD_INPUT, "cannot write the flight log"),
        (["--out", str(tmp_path / "file")], ExitCode.BAD_INPUT, "exists and is not a folder"),
        ([], ExitCode.BAD_INPUT, "notaport", text.replace("19850", "notaport")),
        ([], ExitCode.BAD_INPUT, "port in 1-65535", text.replace("19850", "0")),
        ([], ExitCode.CONNECT, "unknown host", text.replace("127.0.0.1:19850", "no-such-host.invalid:19850")),
        ([], ExitCode.BAD_INPUT, "no such scenario", text.replace("scenario: lmpl", "scenario: nope")),
        (["--guidance", "no_such_field=1", "--out", str(tmp_path / "g")], ExitCode.BAD_INPUT, "no_such_field"),
        (["--guidance", "feedback_gain", "--out", str(tmp_path / "g")], ExitCode.BAD_INPUT, "FIELD=VALUE"),
    ]  # (args, exit code, in the message, profile text)
    for k, (args, code, needle, *prof_text) in enumerate(cases):
        prof = tmp_path / f"p{k}.yaml"
        prof.write_text(prof_text[0] if prof_text else text)
        out = ["--out", str(tmp_path / f"out{k}")] if not args else []
        result = cli("--profile", str(prof), *args, *out)
        assert result.exit_code == code, (needle, result.output)
        lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], result.stderr
        assert result.exception is None or isinstance(result.exception, SystemExit)
        if code == ExitCode.BAD_INPUT:  # refused before anything started: no flight, no run folder
            assert "flying" not in result.stdout and not (tmp_path / f"out{k}").exists(), result.stdout


class FlyProcess:
    """``tornado fly`` in a subprocess whose stdout lines are read as they come."""

    def __init__(self, tmp_path: Path, edit=lambda text: text) -> None:
        prof = tmp_path / "p.yaml"
        text = DRY_RUN.read_text().replace("19850", str(dryrun.free_port())).replace("scenario: lmpl", "scenario: spl")
        prof.write_text(edit(text))
        self.out = tmp_path / "run"
        cmd = [sys.executable, "-m", "tornadodrone.cli", "fly", "--profile", str(prof), "--out", str(self.out)]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def wait_for(self, text: str) -> None:
        """Block until a stdout line contains ``text`` (or fail after READY_TIMEOUT_S)."""
        seen = []
        while True:
            try:
                line = self.lines.get(timeout=READY_TIMEOUT_S)
            except queue.Empty:
                pytest.fail(f"no line with {text!r} within {READY_TIMEOUT_S} s; saw {seen}")
            if line is None:
                pytest.fail(f"the flight ended before {text!r}; saw {seen}")
            seen.append(line.strip())
            if text in line:
                return

    def signal(self, sig: int) -> None:
        os.kill(self.proc.pid, sig)

    def finish(self) -> tuple[int, str]:
        code = self.proc.wait(timeout=READY_TIMEOUT_S)  # stderr is a few lines: it cannot fill the pipe
        return code, self.proc.stderr.read()


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP", "SIGTSTP"])
def test_sigterm_lands_and_flushes_the_log(tmp_path, sig):
    """SIGTERM, a hang-up (the ssh session gone) and Ctrl-Z (a stopped process would stop the setpoints, and
    the firmware would cut the motors in the air) each land the drone and keep its log."""
    fly = FlyProcess(tmp_path)
    fly.wait_for("agent takes over")  # airborne, signal handlers installed
    fly.signal(getattr(signal, sig))
    code, err = fly.finish()
    assert code == ExitCode.INTERRUPTED, err[-2000:]
    s = summary(fly.out)
    assert s["reason"] == f"signal {sig}" and s["events"][-1][1] == "landed, motors off"


def test_second_signal_is_an_emergency_stop(tmp_path):
    fly = FlyProcess(tmp_path, lambda text: text.replace("land_s: 2.0", "land_s: 6.0"))
    fly.wait_for("agent takes over")
    fly.signal(signal.SIGINT)  # first: land (slowly)
    fly.wait_for("land: signal SIGINT")
    fly.signal(signal.SIGINT)  # second: cut the motors now
    code, err = fly.finish()
    assert code == ExitCode.EMERGENCY_STOP, err[-2000:]
    whats = [w for _, w in summary(fly.out)["events"]]
    assert whats[-1] == "motors stopped: emergency stop" and any(w.startswith("land: signal SIGINT") for w in whats)
    assert summary(fly.out)["exit_code"] == ExitCode.EMERGENCY_STOP


def test_controller_choice_reaches_the_emulator_and_dsl_is_refused_for_a_real_flight(tmp_path):
    from tornadodrone.link.dryrun import DryRun
    from tornadodrone.profiles import ProfileError

    for controller, hz in (("crazyflie-pid", 1000), ("dsl", 240)):
        prof = profile(flight={"controller": controller})
        env = DryRun(prof.flight).env
        assert (env.controller, env.physics_hz) == (controller, hz)
    real = load_profile(resolve_profile("vicon", "flight")).model_dump(mode="json")
    real["flight"]["controller"] = "dsl"
    with pytest.raises(ProfileError, match="controller dsl exists only in the emulator"):
        parse_profile(real, "vicon with dsl")
