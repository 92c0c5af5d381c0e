"""The stick-figure animation: which samples it shows, what it draws, how fast."""

import time

import numpy as np
import pytest

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from PIL import Image  # noqa: E402

import twolink_ctl as tc  # noqa: E402
from twolink_ctl.plotting.animation import (DEFAULT_FPS, MIN_FRAMES,  # noqa: E402
                                            GifWriter, arm_animation, frame_indices,
                                            save_arm_gif)


@pytest.fixture(scope="module")
def short_run():
    return tc.simulate("pid", tf=2.0, samples=201)


def test_frames_are_taken_at_the_reduced_rate_from_the_runs_own_samples():
    t = np.linspace(0, 10, 1000)
    frames = frame_indices(t, fps=10)
    assert len(frames) == 101
    assert frames[0] == 0 and frames[-1] == 999
    # each frame is the sample nearest to k / fps: within half a sample spacing
    np.testing.assert_array_less(np.abs(t[frames[:-1]] - np.arange(100) / 10), 0.5 * t[1] + 1e-12)


def test_a_run_that_stopped_at_once_is_shown_in_slow_motion():
    t = np.linspace(0, 0.12, 13)          # e.g. a run that diverged at 0.12 s
    assert frame_indices(t, fps=10).tolist() == list(range(13))
    t = np.linspace(0, 0.5, 51)
    frames = frame_indices(t, fps=10)
    assert len(frames) == MIN_FRAMES and frames[0] == 0 and frames[-1] == 50
    assert frame_indices(np.array([0.0])).tolist() == [0]


def test_the_stick_figure_is_the_arm_at_that_sample(tmp_path):
    coarse = tc.simulate("pid", tf=2.0, samples=11)
    anim = arm_animation(coarse)
    stage = anim.stage
    k = 7
    stage.draw(k)
    q1, q2 = coarse.q[:, k]
    # a1 = a2 = 1 m, base at the origin
    expect_x = [0.0, np.cos(q1), np.cos(q1) + np.cos(q1 + q2)]
    expect_y = [0.0, np.sin(q1), np.sin(q1) + np.sin(q1 + q2)]
    for panel in ("whole", "close"):
        x, y = stage.artists[f"{panel}_pose"].get_data()
        np.testing.assert_allclose(x, expect_x, atol=1e-14)
        np.testing.assert_allclose(y, expect_y, atol=1e-14)
        trail_x, _ = stage.artists[f"{panel}_trail"].get_data()
        assert len(trail_x) == k + 1
        desired_x, _ = stage.artists[f"{panel}_desired_pose"].get_data()
        qd1, qd2 = coarse.q_desired[:, k]
        assert desired_x[-1] == pytest.approx(np.cos(qd1) + np.cos(qd1 + qd2), abs=1e-14)
    assert stage.clock.get_text() == f"t = {coarse.t[k]:5.2f} s"
    # The FuncAnimation renders through the project's writer too.
    anim.save(tmp_path / "a.gif", writer=GifWriter(fps=DEFAULT_FPS))
    with Image.open(tmp_path / "a.gif") as image:
        assert image.n_frames == len(frame_indices(coarse.t)) == 11
    plt.close(stage.fig)


def test_gif_has_one_frame_per_shown_sample_and_nothing_else_is_left(short_run, tmp_path):
    path = tmp_path / "pid_arm.gif"
    count = save_arm_gif(short_run, path)
    assert count == 21
    with Image.open(path) as image:
        assert image.format == "GIF" and image.n_frames == count
        assert image.info["duration"] == 1000 / DEFAULT_FPS
    assert [p.name for p in tmp_path.iterdir()] == ["pid_arm.gif"]
    assert plt.get_fignums() == []


def test_a_ten_second_run_renders_in_a_few_seconds(tmp_path):
    result = tc.simulate("pid")
    start = time.perf_counter()
    count = save_arm_gif(result, tmp_path / "pid_arm.gif")
    elapsed = time.perf_counter() - start
    assert count == 101
    # ~3 s on an idle core; the bound leaves room for a busy machine.
    assert elapsed < 20.0
