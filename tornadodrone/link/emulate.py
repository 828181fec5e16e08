"""``tornado emulate``: serve an emulated Crazyflie on a UDP port until Ctrl-C.

The profile's ``emulate`` section (:class:`~tornadodrone.profiles.EmulateConfig`) says where it listens, which
scenario's world it flies, with which controller and decks, and whether it publishes the
drone and pad over VRPN through the feeder of :mod:`tornadodrone.link.vrpn_feeder`.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any, TextIO

from tornadodrone.errors import INTERRUPT_SIGNALS
from tornadodrone.profiles import (
    EmulateConfig,
    EnvConfig,
    load_profile,
    parse_profile,
    resolve_one_scenario,
    resolve_scenarios,
    with_controller,
)

READY_PREFIX = "ready: "  # the line tests and scripts wait for: "ready: udp://HOST:PORT"


def load_emulate_config(path: str | Path | None, overrides: dict[str, Any], vrpn: bool = False) -> EmulateConfig:
    """The ``emulate`` section of the profile at ``path`` (defaults if None), with ``overrides`` applied and,
    with ``vrpn``, its VRPN publishing on; validated as a whole."""
    data: dict[str, Any] = {}
    source = "<defaults>"
    if path is not None:
        prof = load_profile(path)
        data = prof.emulate.model_dump(mode="json") if prof.emulate is not None else {}
        source = str(path)
    data.update({k: v for k, v in overrides.items() if v is not None})
    if vrpn:
        data["vrpn"] = {**data.get("vrpn", {}), "enabled": True}
    cfg = parse_profile({"emulate": data}, source).emulate  # raises ProfileError naming the field
    resolve_one_scenario(cfg.scenario, f"{source}: emulate.scenario")
    return cfg


def emulator_env(cfg: EmulateConfig) -> EnvConfig:
    """The world the emulator flies: ``cfg.scenario``'s under ``cfg.controller``.

    With ``cfg.pad`` false the pad is a 2 cm tile lying still where the scenario starts it, so a
    program flying anywhere above the floor meets nothing: bitcraze's examples fly around the
    origin, where a scenario's 0.5 m cube stands or moves. (The world always holds a pad; VRPN
    publishes the tile.)
    """
    env = with_controller(load_profile(resolve_scenarios(cfg.scenario)[0]), cfg.controller, "emulate.controller").env
    if cfg.pad:
        return env
    tile = env.pad.model_copy(update={"size_m": 0.02, "top_height_m": 0.02, "motions": ["static"], "tilt_max_deg": 0.0})
    return env.model_copy(update={"pad": tile})


def port_seed(seed: int, port: int) -> int:
    """The world seed of an emulator serving ``port``: the profile's ``seed`` mixed with the port, so that
    emulators on different ports (a swarm, each its own drone) draw different noise, and one seed and port
    draw the same streams each time."""
    import numpy as np

    return int(np.random.SeedSequence([seed, port]).generate_state(1, np.uint64)[0])


def serve(cfg: EmulateConfig, out: TextIO | None = None, stop: threading.Event | None = None,
          state_path: Path | None = None) -> int:  # fmt: skip
    """Run the emulator until ``stop`` is set or SIGINT, SIGTERM or SIGHUP; print the ready line and status lines.

    ``state_path`` keeps the EEPROM and stored params across restarts (see ``CrazyflieEmulator``).

    On a terminal the status line rewrites itself; otherwise each status is a plain line.
    Returns the exit code (0).
    """
    from tornadodrone.link.emulator import CrazyflieEmulator

    env = emulator_env(cfg)
    stop = stop or threading.Event()
    if out is None:  # stdout, or nowhere when it was closed from the start (`>&-`): the emulator serves on
        out = sys.stdout if sys.stdout is not None else open(os.devnull, "w")  # noqa: SIM115 - the process's
    tty = out.isatty()

    gone = []  # set once the reader of ``out`` went away (``tornado emulate | head -1``)

    def write(text: str) -> None:
        """Write to ``out``; a closed pipe stops the status lines, never the emulator."""
        if gone:
            return
        try:
            out.write(text)
            out.flush()
        except (BrokenPipeError, ValueError):  # ValueError: ``out`` closed
            gone.append(True)
            if out is sys.stdout:  # so that the interpreter's last flush at exit does not fail either
                sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - lives as long as the process

    def say(line: str) -> None:
        write(("\r\x1b[K" if tty else "") + line + "\n")

    seed = port_seed(cfg.seed, cfg.port)
    emu = CrazyflieEmulator(env, cfg.host, cfg.port, cfg.drone_start_m, seed,
                            decks=cfg.decks, on_event=say, auto_arm=cfg.auto_arm, state_path=state_path,
                            arena_m=cfg.arena_m, room_m=cfg.room_m)  # fmt: skip
    if threading.current_thread() is threading.main_thread():
        for sig in INTERRUPT_SIGNALS:  # Ctrl-C, SIGTERM and a hang-up stop it cleanly, exit 0
            signal.signal(sig, lambda *_: stop.set())
    feeder = None
    with emu:
        if cfg.vrpn.enabled:
            from tornadodrone.link.vrpn_feeder import VrpnPoseFeeder

            v = cfg.vrpn
            feeder = VrpnPoseFeeder(emu, v.port, v.drone_body, v.pad_body, v.rate_hz, v.noise_m, None, False, seed)
            say(f"vrpn: {v.drone_body}@localhost:{v.port}, {v.pad_body}@localhost:{v.port}")
        world = f"scenario {cfg.scenario}" if cfg.pad else f"scenario {cfg.scenario} without its pad"
        decks = ", ".join(cfg.decks) or "none"
        say(f"{READY_PREFIX}{emu.uri}  ({world}, seed {cfg.seed}, controller {cfg.controller}, decks {decks}; "
            f"Ctrl-C stops)")  # fmt: skip
        try:
            while not stop.wait(cfg.status_period_s):
                line = emu.status_line()
                if tty:
                    write("\r\x1b[K" + line)
                else:
                    say(line)
        finally:
            if feeder is not None:
                feeder.close()
    say(f"stopped: {emu.status_line()}")
    return 0
