"""The GIF: bounded in frames and memory (issue 11, item 15), large enough to read (issue 12)."""

import os
from types import SimpleNamespace

import numpy as np
import pytest

import matplotlib

matplotlib.use("Agg")
from PIL import Image  # noqa: E402

import twolink_ctl as tc  # noqa: E402
from twolink_ctl.plotting import animation  # noqa: E402
from twolink_ctl.plotting.animation import (DEFAULT_FPS, MAX_FRAMES, GifWriter,  # noqa: E402
                                            frame_indices, playback_speed, save_arm_gif)
from twolink_ctl.plotting.style import new_figure  # noqa: E402


def test_a_long_run_gets_at_most_max_frames_spread_evenly_over_it():
    """--tf 300 --samples 30000 asked for 3001 frames, all held in memory at once."""
    t = np.linspace(0.0, 300.0, 30000)
    frames = frame_indices(t)
    assert len(frames) == MAX_FRAMES == 600
    assert frames[0] == 0 and frames[-1] == len(t) - 1
    steps = np.diff(t[frames])
    np.testing.assert_allclose(steps, 300.0 / (MAX_FRAMES - 1), atol=t[1])
    # ...and it plays faster than real time, by this much:
    assert playback_speed(t) == pytest.approx(300.0 / ((MAX_FRAMES - 1) / DEFAULT_FPS))
    assert playback_speed(np.linspace(0.0, 10.0, 1000)) == 1.0
    assert len(frame_indices(t, max_frames=50)) == 50


def test_the_clock_says_when_the_gif_runs_faster_than_the_arm():
    result = tc.simulate("ct", tf=3.0, samples=301)
    assert len(frame_indices(result.t, max_frames=11)) == 11
    stage = animation._Stage(result, playback_speed(result.t, max_frames=11))
    stage.draw(300)
    assert stage.clock.get_text() == "t =  3.00 s  (3x speed)"
    stage = animation._Stage(result, playback_speed(result.t))
    stage.draw(300)
    assert stage.clock.get_text() == "t =  3.00 s"


def test_the_gif_is_large_and_its_text_readable(tmp_path):
    result = tc.simulate("pid", tf=1.0, samples=101)
    path = tmp_path / "pid_arm.gif"
    save_arm_gif(result, path)
    with Image.open(path) as image:
        assert image.size[0] >= 1000 and image.size[1] >= 500
    stage = animation._Stage(result)
    sizes = [text.get_fontsize() for text in stage.fig.findobj(matplotlib.text.Text)
             if text.get_text()]
    assert min(sizes) >= 11          # points: >= 15 pixels at 100 dpi
    assert stage.clock.get_fontsize() >= 13


def _rss_bytes():
    with open("/proc/self/statm") as stream:
        return int(stream.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_frames_stream_to_the_file_and_memory_does_not_grow_with_them(tmp_path):
    """Each grabbed frame is on disk at once, and the writer keeps none of them.

    A 1000 x 540 frame is 1.6 MB as RGB: 100 frames held in memory would
    be 160 MB; streamed, memory grows by less than 40 MB over them.
    """
    if not os.path.exists("/proc/self/statm"):
        pytest.skip("needs /proc to read the memory in use")
    fig, (ax,) = new_figure(size=animation.FIGURE_SIZE)
    ax.set_xlim(0, 100)
    ax.set_ylim(-1, 1)
    line, = ax.plot([], [], color="#c0392b", linewidth=3, animated=True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    writer = GifWriter(fps=DEFAULT_FPS)
    path = tmp_path / "stream.gif"
    sizes, memory = [], []
    with writer.saving(fig, path, 100):
        for k in range(100):
            x = np.arange(k + 1)
            fig.canvas.restore_region(background)
            line.set_data(x, np.sin(x / 7.0))
            fig.draw_artist(line)
            writer.grab_frame()
            sizes.append(path.stat().st_size)
            memory.append(_rss_bytes())
    assert writer.frames == 100
    assert all(b > a for a, b in zip(sizes, sizes[1:]))      # written as they come
    assert memory[-1] - memory[5] < 40e6, (memory[5], memory[-1])
    with Image.open(path) as image:
        assert image.n_frames == 100


def test_each_frame_of_the_file_is_the_canvas_that_was_grabbed(tmp_path):
    """Decoded again (Pillow), frame k shows the canvas at k: deltas and palette are right."""
    fig, (ax,) = new_figure(size=(4.0, 3.0))
    line, = ax.plot([], [], color="#1f5fa8", linewidth=2)
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    path = tmp_path / "check.gif"
    canvases = []
    writer = GifWriter(fps=5)
    with writer.saving(fig, path, 100):
        for k in range(6):
            line.set_data([0, k + 1], [0, (k + 1) * 1.5])
            fig.canvas.draw()
            canvases.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int))
            writer.grab_frame()
        writer.grab_frame()             # an unchanged frame still counts
    with Image.open(path) as image:
        assert image.n_frames == 7
        assert image.info["duration"] == 200 and image.info["loop"] == 0
        for k in range(7):
            image.seek(k)
            decoded = np.asarray(image.convert("RGB")).astype(int)
            expect = canvases[min(k, 5)]
            assert decoded.shape == expect.shape
            # 256 colours from the first frame: anti-aliased edges may move
            # a few levels, the picture does not.
            assert np.abs(decoded - expect).mean() < 0.5
            assert np.mean(np.abs(decoded - expect).max(axis=2) > 40) < 0.002
            assert (decoded[0, 0] == 255).all()          # white stays white


def test_a_writer_that_fails_leaves_no_file(tmp_path, monkeypatch):
    result = tc.simulate("ct", tf=0.5, samples=51)
    path = tmp_path / "ct_arm.gif"

    def broken(self, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(GifWriter, "grab_frame", broken)
    with pytest.raises(OSError, match="disk full"):
        save_arm_gif(result, path)
    assert list(tmp_path.iterdir()) == []


def test_a_hand_made_result_animates_too(tmp_path):
    """Only t, q, q_desired, tool paths, law and scenario are read."""
    real = tc.simulate("ct", tf=0.5, samples=51)
    fake = SimpleNamespace(t=real.t, q=real.q, q_desired=real.q_desired, tool=real.tool,
                           tool_desired=real.tool_desired, law=real.law,
                           scenario=real.scenario, diverged=False, diverged_at=None)
    assert save_arm_gif(fake, tmp_path / "fake.gif") == 20


def test_a_long_runs_trail_is_drawn_with_a_bounded_number_of_points():
    """30000 samples: the trail up to the last one is at most TRAIL_POINTS + 1 points."""
    real = tc.simulate("ct", tf=0.5, samples=51)
    t = np.linspace(0.0, 300.0, 30000)
    q = 0.1 * np.vstack([np.sin(np.pi * t), np.cos(np.pi * t)])
    arm = real.scenario.arm
    fake = SimpleNamespace(t=t, q=q, q_desired=q, tool=tc.tool_position(q, arm),
                           tool_desired=tc.tool_position(q, arm), law=real.law,
                           scenario=real.scenario, diverged=False, diverged_at=None)
    stage = animation._Stage(fake)
    stage.draw(len(t) - 1)
    x, y = stage.artists["close_trail"].get_data()
    assert len(x) <= animation.TRAIL_POINTS + 1
    assert (x[-1], y[-1]) == tuple(fake.tool[:, -1])
    assert x[0] == fake.tool[0, 0]
