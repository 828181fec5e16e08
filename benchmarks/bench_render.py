"""Animation frames: `python benchmarks/bench_render.py` (median seconds a frame, blitted and fully redrawn).

Draws one made-up episode (a descending drone with its trail, a moving pad, the impeller and wind
arrows) at 480 px with SceneRenderer, which restores the axes drawn once and draws only what moves,
and again with the whole 3-D axes redrawn for every frame; prints both medians and their ratio.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from tornadodrone.env.render import SceneFrame, SceneRenderer

LIMITS_M = np.array([[-1.0, 1.0], [-1.0, 1.0], [0.0, 1.5]])


def frames(n: int) -> list[SceneFrame]:
    path = np.column_stack([0.3 * np.sin(np.arange(n) / 8), np.full(n, 0.2), np.linspace(1.2, 0.35, n)])
    return [SceneFrame(t_s=0.1 * k, drone_pos=path[k], pad_pos=np.array([0.3 * np.sin(k / 20), 0.0, 0.3]),
                       pad_size_m=0.3, wind_force_n=np.array([0.02, 0.005, 0.0]), trail=path[:k + 1],
                       nozzle_pos=np.array([0.0, -1.0, 0.3]), jet_dir=np.array([0.0, 1.0, 0.0]),
                       impeller_rpm=8500, target_pos=np.array([0.0, 0.0, 0.5])) for k in range(n)]  # fmt: skip


def median_s(draw, episode: list[SceneFrame]) -> float:
    draw(episode[0])  # the first frame draws the axes
    times = []
    for f in episode[1:]:
        t0 = time.perf_counter()
        draw(f)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def redrawn(renderer: SceneRenderer, first: SceneFrame):
    renderer.rgb(first)  # the legend, which a full redraw draws too

    def draw(f: SceneFrame) -> np.ndarray:
        renderer.draw(f)
        renderer.canvas.draw()  # every artist, the panes, grid, ticks and labels
        return np.asarray(renderer.canvas.buffer_rgba())[..., :3].copy()

    return draw


if __name__ == "__main__":
    episode = frames(80)
    blit = median_s(SceneRenderer(LIMITS_M, title="bench").rgb, episode)
    full = median_s(redrawn(SceneRenderer(LIMITS_M, title="bench"), episode[0]), episode)
    print(f"480 px frame: {blit * 1000:.1f} ms median blitted, {full * 1000:.1f} ms redrawn ({full / blit:.1f}x)")
