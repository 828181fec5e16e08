"""Watch an episode: a run folder's ``traces.npz`` as a GIF or MP4 (3-D view, drone, pad, impeller, wind, time).

``tornado replay RUN --scenario lmpl --episode 3 [--out file.gif|file.mp4]``. Frames are drawn
with :class:`tornadodrone.env.render.SceneRenderer`, the same picture the gymnasium env renders.
MP4 needs an ffmpeg binary: ``pip install imageio-ffmpeg`` (the ``video`` extra) or one on PATH.
"""

from __future__ import annotations

import errno
import logging
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tornadodrone.env import wind
from tornadodrone.env.render import SceneFrame, SceneRenderer, scene_limits
from tornadodrone.errors import refuse_special_file, writing, written_whole
from tornadodrone.profiles import load_profile
from tornadodrone.report.runs import EvalRun, ReportError, ScenarioRun, load_run

log = logging.getLogger(__name__)


def find_scenario(run: EvalRun, scenario: str) -> ScenarioRun:
    """The scenario of ``run`` named ``scenario`` (case-insensitive); :class:`ReportError` lists the ones there."""
    for name, sc in run.scenarios.items():
        if name.lower() == scenario.lower():
            return sc
    raise ReportError(f"{run.folder}: no scenario {scenario!r} (has {', '.join(run.scenarios)})")


def episode_frames(sc: ScenarioRun, episode: int, fps: float, max_frames: int | None = None) -> list[SceneFrame]:
    """Frames of one episode at about ``fps`` frames per simulated second, at most ``max_frames`` (last included)."""
    tr = sc.traces()
    n = tr["active"].shape[1]
    if not 0 <= episode < n:
        raise ReportError(f"{sc.folder}: episode {episode} out of range (0-{n - 1})")
    steps = np.flatnonzero(tr["active"][:, episode])
    t = tr["t_s"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    stride = max(1, round(1.0 / (fps * dt)))
    if max_frames and math.ceil(len(steps) / stride) > max_frames:
        stride = math.ceil(len(steps) / max_frames)
    picks = list(steps[::stride])
    if picks and picks[-1] != steps[-1]:
        picks.append(steps[-1])
    imp = load_profile(sc.folder / "profile.yaml").env.wind.impeller
    rpm = imp.rpm if imp.rpm_range is None else float(np.mean(imp.rpm_range))  # rpm drawn per episode: not traced
    origin, direction = wind.impeller_geometry(imp)
    size = load_profile(sc.folder / "profile.yaml").env.pad.size_m
    drone = tr["drone_pos"][:, episode].astype(float)
    pad = tr["pad_pos"][:, episode].astype(float)
    frames = []
    for k in picks:
        frames.append(SceneFrame(
            t_s=float(t[k]), drone_pos=drone[k], pad_pos=pad[k], pad_size_m=size,
            wind_force_n=tr["wind_force"][k, episode].astype(float), trail=drone[steps[0]:k + 1],
            nozzle_pos=pad[k] + origin if rpm > 0 else None, jet_dir=direction, impeller_rpm=rpm,
            target_pos=tr["target"][k, episode].astype(float),
        ))  # fmt: skip
    return frames


def _draw(frames: list[SceneFrame], limits_m: np.ndarray, title: str, size_px: tuple[int, int],
          on_frame: Callable[[int, int], None] | None = None) -> list[np.ndarray]:  # fmt: skip
    renderer = SceneRenderer(limits_m, size_px=size_px, title=title)
    images = []
    for k, f in enumerate(frames):
        images.append(renderer.rgb(f))
        if on_frame is not None:
            on_frame(k + 1, len(frames))
    renderer.close()
    return images


def write_animation(frames: list[SceneFrame], out: Path, limits_m: np.ndarray, title: str, fps: float,
                    size_px: tuple[int, int] = (480, 480),
                    on_frame: Callable[[int, int], None] | None = None) -> Path:  # fmt: skip
    """Draw ``frames`` and write them to ``out`` (.gif with Pillow, .mp4 with ffmpeg) playing at ``fps``.

    ``on_frame(done, total)`` is called after each frame is drawn (progress bars).
    """
    _check_suffix(out)
    _check_writable(out)
    return _write_images(_draw(frames, limits_m, title, size_px, on_frame), out, fps)


def _check_suffix(out: Path) -> None:
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ReportError(f"{out}: write a .gif or an .mp4")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ReportError(f"{out}: MP4 needs imageio-ffmpeg (pip install imageio-ffmpeg); or a .gif") from None


def _check_writable(out: Path) -> None:
    """Raise, before any frame is drawn, the ``OSError`` writing ``out`` would raise; leave nothing new behind.

    Its folder a file, a name too long, no access: refused at once, not after a minute of drawing.
    """
    refuse_special_file(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    existed = out.exists()
    with writing(out), open(out, "ab"):
        pass
    if not existed:
        out.unlink()


def _write_images(images: list[np.ndarray], out: Path, fps: float) -> Path:
    """(H, W, 3) uint8 images as a GIF (Pillow) or an MP4 (ffmpeg) playing at ``fps``, after :func:`_check_writable`.

    Written to a temporary file beside ``out`` and renamed over it once whole (an MP4 once ffmpeg reads
    every frame back: ffmpeg says nothing to us when its last write fails), so a full disk leaves no cut
    file and no earlier one destroyed.

    Raises:
        OSError: naming ``out``, when it cannot be written whole.
    """
    with written_whole(out) as tmp:
        if out.suffix.lower() == ".gif":
            from PIL import Image  # Pillow, which matplotlib brings: no imageio needed for a GIF

            pics = [Image.fromarray(im).quantize(colors=128, method=Image.Quantize.FASTOCTREE) for im in images]
            pics[0].save(tmp, format="GIF", save_all=True, append_images=pics[1:], duration=round(1000 / fps),
                         loop=0, optimize=True)  # fmt: skip
        else:
            import imageio_ffmpeg

            size_px = (images[0].shape[1], images[0].shape[0])
            writer = imageio_ffmpeg.write_frames(str(tmp), size_px, fps=fps, macro_block_size=16, quality=6,
                                                 ffmpeg_log_level="quiet")  # fmt: skip
            writer.send(None)
            for im in images:
                writer.send(np.ascontiguousarray(im))
            writer.close()
            try:
                frames, _ = imageio_ffmpeg.count_frames_and_secs(str(tmp))
            except (RuntimeError, OSError):
                frames = 0
            if frames != len(images):
                raise OSError(errno.EIO, f"ffmpeg wrote {frames} of {len(images)} frames (a full disk?)")
    log.info("wrote %s: %d frames", out, len(images))
    return out


def replay_scenario(sc: ScenarioRun, episode: int, out: Path, fps: float = 10.0, max_frames: int | None = None,
                    play_fps: float | None = None, size_px: tuple[int, int] = (480, 480),
                    on_frame: Callable[[int, int], None] | None = None) -> Path:  # fmt: skip
    """Write episode ``episode`` of a loaded scenario run to ``out`` (see :func:`replay`)."""
    frames = episode_frames(sc, episode, fps, max_frames)
    if not frames:
        raise ReportError(f"{sc.folder}: episode {episode} has no traced steps")
    points = np.concatenate([frames[-1].trail, np.array([f.pad_pos for f in frames])])
    title = episode_title(sc, episode)
    if play_fps is None:  # real time
        gaps = np.diff([f.t_s for f in frames])
        play_fps = 1.0 / float(np.median(gaps)) if len(gaps) and np.median(gaps) > 0 else fps
    return write_animation(frames, Path(out), scene_limits(points), title, play_fps, size_px, on_frame)


def episode_title(sc: ScenarioRun, episode: int, run_label: str = "") -> str:
    """``run label`` over ``SCENARIO ep k (outcome, offset)``: two short lines that fit a small frame."""
    row = sc.episodes.iloc[episode]
    offset = row.get("touchdown_offset_cm")
    landed = f", {offset:.1f} cm" if row["outcome"] == "success" and offset == offset else ""
    line = f"{sc.name} ep {episode} ({row['outcome']}{landed})"
    return f"{run_label}\n{line}" if run_label else line


def replay_side_by_side(panels: list[tuple[str, ScenarioRun, int]], out: Path, fps: float = 10.0,
                        max_frames: int | None = None, play_fps: float | None = None,
                        size_px: tuple[int, int] = (360, 360)) -> list[str]:  # fmt: skip
    """One animation of several runs' episodes, side by side on the same axes limits and clock, into ``out``.

    ``panels``: (run label, scenario run, episode index) per panel, left to right. Each panel is
    ``size_px``; an episode that ends sooner holds its last frame while the others go on. A panel whose
    episode has no traced step (a flight that ended before the agent flew) is left out.

    Returns:
        The labels of the panels drawn; empty, and nothing written, when no episode has a traced step.
    """
    _check_suffix(Path(out))
    kept = [(panel, frames) for panel in panels if (frames := episode_frames(panel[1], panel[2], fps, max_frames))]
    if not kept:
        return []
    _check_writable(Path(out))
    panels, sets = [p for p, _ in kept], [f for _, f in kept]
    points = np.concatenate([np.concatenate([f[-1].trail, np.array([x.pad_pos for x in f])]) for f in sets])
    limits = scene_limits(points)
    drawn = [_draw(f, limits, episode_title(sc, ep, label), size_px)
             for f, (label, sc, ep) in zip(sets, panels, strict=True)]  # fmt: skip
    n = max(len(d) for d in drawn)
    images = [np.hstack([d[min(k, len(d) - 1)] for d in drawn]) for k in range(n)]
    if play_fps is None:
        gaps = np.diff([f.t_s for f in max(sets, key=len)])
        play_fps = 1.0 / float(np.median(gaps)) if len(gaps) and np.median(gaps) > 0 else fps
    _write_images(images, Path(out), play_fps)
    return [label for label, _, _ in panels]


def replay(run_dir: Path, scenario: str, episode: int, out: Path | None = None, fps: float = 10.0,
           max_frames: int | None = None, play_fps: float | None = None, size_px: tuple[int, int] = (480, 480),
           on_frame: Callable[[int, int], None] | None = None) -> Path:  # fmt: skip
    """Write episode ``episode`` of ``scenario`` in run folder ``run_dir`` as an animation; return its path.

    Args:
        out: ``.gif`` or ``.mp4``; default ``RUN/replay_<scenario>_ep<episode>.gif``.
        fps: frames per simulated second.
        max_frames: cap on the number of frames (a longer episode is thinned).
        play_fps: playback rate; default real time (1 / the simulated time between frames).
        on_frame: called with ``(done, total)`` after each frame is drawn.
    """
    run = load_run(Path(run_dir))
    if not isinstance(run, EvalRun):
        raise ReportError(f"{run_dir}: a training run has no episode traces (use an eval, baseline or fly run)")
    sc = find_scenario(run, scenario)
    out = Path(out) if out else Path(run_dir) / f"replay_{sc.name.lower()}_ep{episode}.gif"
    return replay_scenario(sc, episode, out, fps, max_frames, play_fps, size_px, on_frame)
