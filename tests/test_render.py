"""SceneRenderer: a frame's image depends on that frame only, whatever was drawn before it."""

import numpy as np

from tornadodrone.env.render import MAX_BACKGROUNDS, PAD, WIND, SceneFrame, SceneRenderer

LIMITS_M = np.array([[-1.0, 1.0], [-1.0, 1.0], [0.0, 1.5]])


def frame(k: int, wind_n: float = 0.02) -> SceneFrame:
    pos = np.array([0.4 * np.sin(k / 5), 0.2, 1.2 - 0.05 * k])
    return SceneFrame(t_s=0.1 * k, drone_pos=pos, pad_pos=np.array([0.3 * np.cos(k / 4), 0.0, 0.3]), pad_size_m=0.3,
                      wind_force_n=np.array([wind_n, 0.0, 0.0]), trail=np.linspace(pos + 0.3, pos, k + 2),
                      nozzle_pos=np.array([0.0, -0.8, 0.3]), jet_dir=np.array([0.0, 1.0, 0.0]), impeller_rpm=8500,
                      target_pos=np.array([0.0, 0.0, 0.5]))  # fmt: skip


def pixels(image: np.ndarray, colour: str) -> int:
    """How many pixels are within 40 of ``colour`` on every channel."""
    from matplotlib.colors import to_rgb

    rgb = np.array(to_rgb(colour)) * 255
    return int((np.abs(image.astype(float) - rgb) < 40).all(axis=2).sum())


def test_a_frame_drawn_again_is_the_same_image_with_nothing_left_from_the_frames_between():
    renderer = SceneRenderer(LIMITS_M, title="agent")
    first = renderer.rgb(frame(0))
    middle = [renderer.rgb(frame(k)) for k in (5, 12, 3)]
    assert all(not np.array_equal(first, m) for m in middle)
    again = renderer.rgb(frame(0))
    assert np.array_equal(first, again)
    fresh = SceneRenderer(LIMITS_M, title="agent").rgb(frame(0))
    assert np.array_equal(first, fresh)


def test_the_wind_arrow_and_its_legend_entry_come_and_go_with_the_wind():
    renderer = SceneRenderer(LIMITS_M)
    windy, calm = renderer.rgb(frame(4, wind_n=0.05)), renderer.rgb(frame(4, wind_n=0.0))
    assert pixels(windy, WIND) > 40 and pixels(calm, WIND) <= 2  # arrow and legend line gone (2: antialiased blends)
    assert pixels(calm, PAD) > 100
    assert np.array_equal(renderer.rgb(frame(4, wind_n=0.05)), windy)


def test_a_renderer_drawing_many_episodes_keeps_a_bounded_number_of_backgrounds():
    """The impeller's rpm is in the legend and a gymnasium env draws a new one each episode."""
    renderer = SceneRenderer(LIMITS_M)
    first = renderer.rgb(frame(2)._replace(impeller_rpm=3000.0))
    for rpm in range(3100, 6000, 100):
        renderer.rgb(frame(2)._replace(impeller_rpm=float(rpm)))
    assert len(renderer._backgrounds) <= MAX_BACKGROUNDS
    assert np.array_equal(renderer.rgb(frame(2)._replace(impeller_rpm=3000.0)), first)  # drawn again, the same
