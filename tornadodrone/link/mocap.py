"""Motion-capture sources for flight. A source returns the latest frame, or None when none is new.

Quaternions are scalar-last ``[qx, qy, qz, qw]``, positions [m, world].
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import NamedTuple, Protocol

import numpy as np

from tornadodrone.link.emulator import CrazyflieEmulator


class MocapFrame(NamedTuple):
    t_s: float  # monotonic time the frame was taken
    drone_pos: np.ndarray  # (3,)
    drone_quat: np.ndarray  # (4,)
    pad_pos: np.ndarray  # (3,) centre of the pad's top face
    pad_quat: np.ndarray  # (4,)


class MocapSource(Protocol):
    def read(self) -> MocapFrame | None: ...

    def close(self) -> None: ...


class SimMocap:
    """Poses of the emulated drone and pad, with Gaussian noise, at ``rate_hz``.

    ``pause_after_s`` makes it stop delivering frames (a dropout) that many seconds after creation.
    """

    def __init__(self, emulator: CrazyflieEmulator, rate_hz: float = 100.0, noise_m: float = 0.001,
                 pause_after_s: float | None = None, seed: int = 0) -> None:  # fmt: skip
        self.emu, self.period, self.noise = emulator, 1.0 / rate_hz, noise_m
        self.pause_after_s = pause_after_s
        self._rng = np.random.default_rng(seed)
        self._t0 = time.monotonic()
        self._last = -np.inf

    def read(self) -> MocapFrame | None:
        now = time.monotonic()
        if self.pause_after_s is not None and now - self._t0 >= self.pause_after_s:
            return None
        if now - self._last < self.period:
            return None
        self._last = now
        pos, quat, pad, pad_quat = self.emu.poses()
        n = self._rng.normal(0.0, self.noise, 6)
        return MocapFrame(now, pos + n[:3], quat, pad + n[3:], pad_quat)

    def close(self) -> None:
        pass


class MocapError(Exception):
    """No usable motion-capture stream; the message is one line naming the host."""


# Backends whose connect call loops or blocks without releasing the GIL when no server answers, so no
# thread can time it out (libmotioncapture's vicon.cpp retries Connect forever; optitrack waits on a
# reply): measured here, `motioncapture.connect("vicon", {"hostname": "vicon"})` froze every thread.
PROBED_KINDS = ("vicon", "optitrack", "qualisys")
_PROBE = "import motioncapture, sys; motioncapture.connect(sys.argv[1], {'hostname': sys.argv[2]}); print('ok')"


def probe_server(kind: str, host: str, timeout_s: float) -> str | None:
    """Connect once from a child process, killed after ``timeout_s``: None if the server answered,
    else why not (one line)."""
    try:
        res = subprocess.run([sys.executable, "-c", _PROBE, kind, host], capture_output=True, text=True,
                             timeout=timeout_s, stdin=subprocess.DEVNULL)  # fmt: skip
    except subprocess.TimeoutExpired:
        return f"no {kind} server answered within {timeout_s:.1f} s"
    if res.returncode == 0 and res.stdout.strip() == "ok":
        return None
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"connect failed (exit {res.returncode})"


class MotionCaptureSource:
    """Drone and pad poses from a motion-capture system through the ``motioncapture`` package.

    A worker thread calls ``waitForNextFrame`` (which releases the GIL) and keeps the latest pose
    of each body with the time it arrived; :meth:`read` returns a frame once both bodies have a
    pose newer than the last frame returned. A drone pose equal, bit for bit, to the one before it
    is not a new pose: a tracked body's pose carries the cameras' noise in every frame, so a repeat
    is a frozen tracker or a server resending what it last had. The frames stop, and the flight's
    stale-mocap rule holds and then lands, as on a dropout. (The pad is exempt: a pad may be a fixed
    body its user publishes.) Construction waits at most ``timeout_s`` for both
    bodies (some backends block forever when no server answers; the worker thread absorbs that).
    A backend in ``PROBED_KINDS`` is first connected to from a child process, also within
    ``timeout_s``, because its connect call would freeze this one.
    """

    def __init__(self, kind: str, host: str, drone_body: str, pad_body: str, timeout_s: float = 3.0) -> None:
        self.kind, self.host, self.names = kind, host, (drone_body, pad_body)
        self._latest: dict[str, tuple[float, np.ndarray, np.ndarray]] = {}
        self._seen: set[str] = set()
        self._error: str | None = None
        self._stop = threading.Event()
        self._last_t = -np.inf
        self._lock = threading.RLock()
        self._arrived = threading.Condition(self._lock)  # notified on every pose kept and on a failure
        if kind in PROBED_KINDS:
            why = probe_server(kind, host, timeout_s)
            if why is not None:
                raise MocapError(f"{kind}://{host}: {why}")
        self._thread = threading.Thread(target=self._work, daemon=True)
        self._thread.start()
        ready = self.wait_for(lambda s: s._error is not None or all(n in s._latest for n in s.names), timeout_s)
        if ready and not self._error:
            return
        self._stop.set()
        self._thread.join(timeout=0.5)  # a backend still trying to connect may take longer; it is a daemon
        where = f"{kind}://{host}"
        if self._error:
            raise MocapError(f"{where}: {self._error}")
        if not self._seen:
            raise MocapError(f"{where}: no motion-capture frames within {timeout_s:.1f} s")
        missing = [n for n in self.names if n not in self._seen]
        raise MocapError(f"{where}: rigid body {', '.join(map(repr, missing))} not in the stream "
                         f"(seen: {', '.join(sorted(self._seen))})")  # fmt: skip

    def _work(self) -> None:
        try:
            import motioncapture

            mc = motioncapture.connect(self.kind, {"hostname": self.host})
        except Exception as exc:  # noqa: BLE001 - any backend failure ends the stream, with its message
            with self._arrived:
                self._error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                self._arrived.notify_all()
            return
        while not self._stop.is_set():
            mc.waitForNextFrame()
            now = time.monotonic()
            bodies = mc.rigidBodies
            with self._lock:
                for name, body in bodies.items():
                    self._seen.add(name)
                    if name in self.names:
                        q = body.rotation  # motioncapture's Quaternion (x, y, z, w accessors)
                        pose = (np.array(body.position, float), np.array([q.x, q.y, q.z, q.w]))
                        if name == self.names[0] and self._repeats(self._latest.get(name), pose):
                            continue
                        self._latest[name] = (now, *pose)
                self._arrived.notify_all()

    def wait_for(self, predicate: Callable[[MotionCaptureSource], bool], timeout_s: float) -> bool:
        """Block until ``predicate(self)`` holds, checked whenever a pose arrives; False after ``timeout_s``."""
        with self._arrived:
            return self._arrived.wait_for(lambda: predicate(self), timeout=timeout_s)

    @staticmethod
    def _repeats(last: tuple[float, np.ndarray, np.ndarray] | None, pose: tuple[np.ndarray, np.ndarray]) -> bool:
        return last is not None and np.array_equal(last[1], pose[0]) and np.array_equal(last[2], pose[1])

    def read(self) -> MocapFrame | None:
        with self._lock:
            if not all(n in self._latest for n in self.names):
                return None
            (td, dp, dq), (tp, pp, pq) = (self._latest[n] for n in self.names)
        t = min(td, tp)
        if t <= self._last_t:
            return None
        self._last_t = t
        return MocapFrame(t, dp, dq, pp, pq)

    def close(self) -> None:
        # Join: motioncapture's VRPN backend keeps one global instance, so two live connections mix.
        self._stop.set()
        self._thread.join(timeout=2.0)
