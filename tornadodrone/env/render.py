"""Draw one moment of a landing episode in 3-D: drone, pad, impeller jet and wind (matplotlib, offscreen).

Used by the gymnasium env (``render_mode="rgb_array"`` / ``"human"``) and by ``tornado replay``.
Everything is drawn from a :class:`SceneFrame`, so the same picture comes from a live World
or from a run folder's ``traces.npz``.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Line3D, Line3DCollection

DRONE, PAD, IMPELLER, WIND, TARGET = "tab:blue", "tab:red", "tab:green", "tab:purple", "0.4"
WIND_ARROW_M_PER_N = 4.0  # wind arrow length per newton (0.05 N -> 0.2 m), capped below
WIND_ARROW_MAX_M = 0.6
JET_ARROW_M = 0.35  # impeller arrow length when it runs
MAX_BACKGROUNDS = 4  # drawn axes kept per renderer, one per set of legend entries (wind on and off, ...)
DRONE_ARM_DRAW_M = 0.12  # arm half-length as drawn (the real 0.046 m is invisible at arena scale)


class SceneFrame(NamedTuple):
    """What is drawn at one time (one drone). Positions [m, world], z up."""

    t_s: float  # episode time [s]
    drone_pos: np.ndarray  # (3,) [m, world]
    pad_pos: np.ndarray  # (3,) [m, world] centre of the pad's top face
    pad_size_m: float  # side of the pad cube [m]
    wind_force_n: np.ndarray  # (3,) [N, world] wind on the drone (training force + impeller jet)
    trail: np.ndarray  # (k, 3) [m, world] drone positions so far (may be empty)
    drone_rot: np.ndarray | None = None  # (3, 3) body -> world; None draws the frame level
    nozzle_pos: np.ndarray | None = None  # (3,) [m, world]; None: no impeller
    jet_dir: np.ndarray | None = None  # (3,) unit vector [world] the impeller blows along
    impeller_rpm: float = 0.0
    target_pos: np.ndarray | None = None  # (3,) [m, world] the PID's target


def scene_limits(points: np.ndarray, margin_m: float = 0.3) -> np.ndarray:
    """Axis limits (3, 2) [m] around ``points`` (k, 3): floor included, x and y spans equal and at least 1 m."""
    lo, hi = points.min(axis=0) - margin_m, points.max(axis=0) + margin_m
    centre, half = (lo[:2] + hi[:2]) / 2, max((hi[:2] - lo[:2]).max() / 2, 0.5)
    return np.array([[centre[0] - half, centre[0] + half], [centre[1] - half, centre[1] + half],
                     [0.0, max(hi[2], 0.5)]])  # fmt: skip


class SceneRenderer:
    """An offscreen figure that turns :class:`SceneFrame` into (H, W, 3) uint8 images.

    The axes (panes, grid, ticks, labels, legend) do not change between frames, since the limits
    and the view are fixed: they are drawn once and each frame restores that picture and draws only
    the moving artists on it, three to five times faster than redrawing the whole axes
    (``benchmarks/bench_render.py``).
    """

    def __init__(self, limits_m: np.ndarray, size_px: tuple[int, int] = (480, 480), dpi: int = 80,
                 title: str = "") -> None:  # fmt: skip
        self.limits_m = np.asarray(limits_m, float)  # (3, 2) [m]
        self.title = title
        self.fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = ax = self.fig.add_subplot(projection="3d")
        self.fig.subplots_adjust(left=0.0, right=0.96, bottom=0.07, top=0.9)
        for k, name in enumerate("xyz"):
            getattr(ax, f"set_{name}lim")(*self.limits_m[k])
            getattr(ax, f"set_{name}label")(f"{name} [m]", labelpad=-8)
            getattr(ax, f"{name}axis").set_major_locator(MaxNLocator(4))
        ax.tick_params(labelsize=6, pad=-2)
        ax.set_box_aspect(tuple(np.ptp(self.limits_m, axis=1)))  # one metre is one metre on every axis
        # A figure text, not the axes title: the axes place their title while drawing, which frames skip.
        self._title = self.fig.text(0.48, 0.985, "", ha="center", va="top", fontsize=9)

        def line(**style) -> Line3D:
            return ax.plot([], [], [], **style)[0]

        self._pad_top = line(color=PAD, lw=2)
        self._pad_edges = [line(color=PAD, lw=0.8, alpha=0.5) for _ in range(4)]  # the cube's sides down to its base
        self._trail = line(color=DRONE, lw=0.8, alpha=0.5)
        self._arms = [line(color=DRONE, lw=2.5) for _ in range(2)]
        self._body = line(color=DRONE, ls="", marker="o", ms=4.5)
        self._height = line(color=DRONE, lw=0.5, ls=":")  # height line to the floor
        self._target = line(color=TARGET, ls="", marker="x", ms=4.5, mew=1.5)
        self._arrows: list[Line3DCollection] = []  # impeller jet and wind: new each frame (ax.quiver)
        # legend entries -> the axes drawn with that legend, the latest few: the impeller's rpm is in the
        # legend and a gymnasium env draws a new one each episode, so an unbounded cache would grow forever
        self._backgrounds: OrderedDict[tuple, object] = OrderedDict()
        self._last: SceneFrame | None = None  # the frame the moving artists are set to

    def draw(self, f: SceneFrame) -> None:
        """Set the moving artists to frame ``f`` (drawn by :meth:`rgb`)."""
        self._pad(f)
        self._drone(f)
        self._wind(f)
        wind_mn = 1000 * float(np.linalg.norm(f.wind_force_n))
        head = f"{self.title}  " if self.title else ""
        self._title.set_text(f"{head}t = {f.t_s:5.2f} s   wind {wind_mn:5.1f} mN")

    def _pad(self, f: SceneFrame) -> None:
        h = f.pad_size_m / 2
        x, y, z = f.pad_pos
        sq = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]]) + [x, y]
        self._pad_top.set_data_3d(sq[:, 0], sq[:, 1], np.full(5, z))
        for edge, (cx, cy) in zip(self._pad_edges, sq[:4], strict=True):
            edge.set_data_3d([cx, cx], [cy, cy], [z, max(z - f.pad_size_m, 0.0)])

    def _drone(self, f: SceneFrame) -> None:
        p = np.asarray(f.drone_pos, float)
        trail = np.asarray(f.trail, float).reshape(-1, 3) if len(f.trail) > 1 else np.empty((0, 3))
        self._trail.set_data_3d(*trail.T)
        rot = np.eye(3) if f.drone_rot is None else f.drone_rot
        for line, arm in zip(self._arms, (np.array([1.0, 1.0, 0.0]), np.array([1.0, -1.0, 0.0])), strict=True):
            d = rot @ (arm / np.sqrt(2)) * DRONE_ARM_DRAW_M  # X frame, as the cf2x
            line.set_data_3d(*np.column_stack([p - d, p + d]))
        self._body.set_data_3d([p[0]], [p[1]], [p[2]])
        self._height.set_data_3d([p[0], p[0]], [p[1], p[1]], [0.0, p[2]])
        target = np.full(3, np.nan) if f.target_pos is None else np.asarray(f.target_pos, float)
        self._target.set_data_3d([target[0]], [target[1]], [target[2]])

    def _wind(self, f: SceneFrame) -> None:
        for arrow in self._arrows:
            arrow.remove()
        self._arrows = []
        if self._impeller_runs(f):
            self._arrows.append(self.ax.quiver(*f.nozzle_pos, *(JET_ARROW_M * np.asarray(f.jet_dir)), color=IMPELLER,
                                               lw=2, arrow_length_ratio=0.3))  # fmt: skip
        if self._wind_blows(f):
            force = np.asarray(f.wind_force_n, float)
            mag = float(np.linalg.norm(force))
            length = min(WIND_ARROW_M_PER_N * mag, WIND_ARROW_MAX_M)
            self._arrows.append(self.ax.quiver(*f.drone_pos, *(force / mag * length), color=WIND, lw=1.5,
                                               arrow_length_ratio=0.3))  # fmt: skip

    @staticmethod
    def _impeller_runs(f: SceneFrame) -> bool:
        return f.nozzle_pos is not None and f.jet_dir is not None and f.impeller_rpm > 0

    @staticmethod
    def _wind_blows(f: SceneFrame) -> bool:
        return float(np.linalg.norm(f.wind_force_n)) > 1e-6

    def _legend(self, f: SceneFrame) -> tuple[tuple[str, dict], ...]:
        """The legend's (label, line style) entries for frame ``f``: what it draws."""
        entries = [("pad", {"color": PAD, "lw": 2}), ("drone", {"color": DRONE, "ls": "", "marker": "o"})]
        if f.target_pos is not None:
            entries.append(("PID target", {"color": TARGET, "ls": "", "marker": "x", "mew": 1.5}))
        if self._impeller_runs(f):
            entries.append((f"impeller {f.impeller_rpm:.0f} rpm", {"color": IMPELLER, "lw": 2}))
        if self._wind_blows(f):
            entries.append(("wind on drone", {"color": WIND, "lw": 1.5}))
        return tuple(entries)

    def _background(self, f: SceneFrame) -> object:
        """The axes with the legend of frame ``f`` and nothing moving, drawn once per set of legend entries."""
        entries = self._legend(f)
        key = tuple(label for label, _ in entries)  # each label has one style
        if key not in self._backgrounds:
            moving = self._moving()
            for artist in moving:
                artist.set_visible(False)
            handles = [Line2D([], [], **style) for _, style in entries]
            self.ax.legend(handles, [label for label, _ in entries], loc="upper left", fontsize=6, framealpha=0.6)
            self.canvas.draw()  # also fixes the projection (ax.M) the moving artists are drawn with
            self._backgrounds[key] = self.canvas.copy_from_bbox(self.fig.bbox)
            while len(self._backgrounds) > MAX_BACKGROUNDS:
                self._backgrounds.popitem(last=False)
            for artist in moving:
                artist.set_visible(True)
        self._backgrounds.move_to_end(key)
        return self._backgrounds[key]

    def _moving(self) -> list:
        return [self._pad_top, *self._pad_edges, self._trail, *self._arms, self._body, self._height, self._target,
                *self._arrows, self._title]  # fmt: skip

    def rgb(self, f: SceneFrame | None = None) -> np.ndarray:
        """The figure as an (H, W, 3) uint8 image; draws ``f`` first if given."""
        if f is not None:
            self.draw(f)
            self._last = f
        if self._last is None:  # nothing drawn yet: the bare axes
            self.canvas.draw()
        else:
            self.canvas.restore_region(self._background(self._last))
            for artist in self._moving():
                if isinstance(artist, Line3DCollection):
                    artist.do_3d_projection()  # a collection projects in Axes3D.draw, which is skipped here
                self.ax.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.fig.clear()


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) body -> world from a unit quaternion (4,) [qx, qy, qz, qw] (scalar last)."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip
