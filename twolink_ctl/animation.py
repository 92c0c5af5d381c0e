"""The arm moving: a stick-figure animation of a simulation run.

Left, the whole arm in its vertical plane (base at the origin, gravity
along -y), with the pose the reference asks for drawn dashed behind it;
right, a close-up of the tool, where the real and desired tool trails can
be told apart (the tool moves a few centimetres, the arm is 2 m long).

Frames are taken from the run's own samples at a reduced rate (10 frames
per simulated second by default), so the GIF plays in real time and takes
a few seconds to render.

Examples
--------
>>> import tempfile, pathlib
>>> import twolink_ctl as tc
>>> from twolink_ctl.animation import frame_indices, save_arm_gif
>>> result = tc.simulate("ct", tf=3.0, samples=301)
>>> frames = frame_indices(result.t, fps=10)   # sample k at t = k / 100 s
>>> len(frames), frames[:4].tolist()
(31, [0, 10, 20, 30])
>>> with tempfile.TemporaryDirectory() as folder:
...     save_arm_gif(result, pathlib.Path(folder) / "ct_arm.gif")
31
"""

from __future__ import annotations

import numpy as np
from matplotlib.animation import AbstractMovieWriter

from .dynamics import elbow_position, tool_position
from .files import atomic_path

__all__ = ["arm_animation", "save_arm_gif", "frame_indices", "GifWriter", "DEFAULT_FPS"]

#: Frames per simulated second: smooth enough to follow the arm, few
#: enough that a 10 s run renders in a few seconds.
DEFAULT_FPS = 10

_LINK_STYLE = {"color": "#333333", "linewidth": 4.0, "solid_capstyle": "round",
               "marker": "o", "markersize": 7, "markerfacecolor": "white",
               "markeredgecolor": "#333333", "markeredgewidth": 1.5, "zorder": 4}
_DESIRED_POSE_STYLE = {"color": "0.55", "linewidth": 1.5, "linestyle": (0, (4, 2)),
                       "zorder": 3}


#: A run too short for this many frames at `fps` (one that diverged at
#: once) is shown in slow motion, on this many of its samples.
MIN_FRAMES = 20


def frame_indices(t, fps=DEFAULT_FPS):
    """Indices of the samples shown, about `fps` per second of `t` [s].

    Always includes the first and the last sample; a run that would get
    fewer than :data:`MIN_FRAMES` frames gets that many (or all its
    samples), shown in slow motion.
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return np.arange(len(t))
    if (t[-1] - t[0]) * fps < MIN_FRAMES:
        return np.unique(np.linspace(0, len(t) - 1, min(len(t), MIN_FRAMES)).round().astype(int))
    wanted = np.arange(t[0], t[-1], 1.0 / fps)
    after = np.searchsorted(t, wanted).clip(1, len(t) - 1)
    before = after - 1
    nearest = np.where(wanted - t[before] <= t[after] - wanted, before, after)
    return np.unique(np.append(nearest, len(t) - 1))


def _limits(points, pad, min_span):
    """Square-ish limits around `points` (shape (2, N)), padded."""
    low, high = np.min(points, axis=1), np.max(points, axis=1)
    centre, span = (low + high) / 2, np.maximum(high - low, min_span) * (1 + 2 * pad)
    span = np.full(2, span.max())
    return [(c - s / 2, c + s / 2) for c, s in zip(centre, span)]


def _box(points, pad, min_span):
    """Limits around `points` (shape (2, N)), padded, each axis on its own."""
    low, high = np.min(points, axis=1), np.max(points, axis=1)
    centre, span = (low + high) / 2, np.maximum(high - low, min_span) * (1 + 2 * pad)
    return [(c - s / 2, c + s / 2) for c, s in zip(centre, span)]


def _pose(q, arm):
    """x and y of base, elbow and tool, for one configuration."""
    elbow, tool = elbow_position(q, arm), tool_position(q, arm)
    return [0.0, elbow[0], tool[0]], [0.0, elbow[1], tool[1]]


class _Stage:
    """The figure of the animation and how to draw sample `k` on it.

    Attributes
    ----------
    fig : Figure
    artists : dict
        The moving lines: ``{whole,close}_{pose,desired_pose,trail,desired_trail}``.
    clock : Text
        The time stamp.
    """

    def __init__(self, result, dpi=None):
        import matplotlib.pyplot as plt

        from .plots import DESIRED_STYLE, TOOL_STYLE, figure_title

        self.result = result
        arm = result.scenario.arm
        tool, tool_desired = result.tool, result.tool_desired
        self.tool, self.tool_desired = tool, tool_desired

        fig, (whole, close) = plt.subplots(1, 2, figsize=(9.0, 4.6), dpi=dpi, layout="constrained",
                                           gridspec_kw={"width_ratios": (1.15, 1.0)})
        reach = arm.a1 + arm.a2
        everything = np.hstack([elbow_position(result.q, arm), tool, tool_desired,
                                np.zeros((2, 1))])
        for ax, (xlim, ylim), title in (
                (whole, _limits(everything, 0.08, reach / 4), "arm in the vertical plane"),
                (close, _box(np.hstack([tool, tool_desired]), 0.12, reach / 200),
                 "tool close-up (axes not to scale)")):
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            ax.set_xlabel("$x$ [m]")
            ax.set_ylabel("$y$ [m]")
            ax.set_title(title, fontsize=10)
            ax.grid(True, alpha=0.35)
        whole.set_aspect("equal")
        whole.plot([0.0], [0.0], marker="^", markersize=12, color="#333333", zorder=5)

        artists = {}
        for name, ax in (("whole", whole), ("close", close)):
            artists[f"{name}_desired_trail"], = ax.plot([], [], label="desired tool path",
                                                        **DESIRED_STYLE)
            artists[f"{name}_trail"], = ax.plot([], [], label="real tool path", **TOOL_STYLE)
            artists[f"{name}_desired_pose"], = ax.plot([], [], label="desired pose",
                                                       **_DESIRED_POSE_STYLE)
            artists[f"{name}_pose"], = ax.plot([], [], label="arm", **_LINK_STYLE)
        close.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                     fontsize=9)
        clock = whole.text(0.03, 0.95, "", transform=whole.transAxes, va="top",
                           fontsize=11, family="monospace",
                           bbox={"facecolor": "white", "edgecolor": "0.7", "alpha": 0.9})
        fig.suptitle(figure_title("Two-link arm", result), fontsize=11)
        self.fig, self.artists, self.clock = fig, artists, clock

    def draw(self, k):
        """Show sample `k`; return the artists that changed."""
        result, arm = self.result, self.result.scenario.arm
        tool, tool_desired = self.tool, self.tool_desired
        for name in ("whole", "close"):
            self.artists[f"{name}_trail"].set_data(tool[0, :k + 1], tool[1, :k + 1])
            self.artists[f"{name}_desired_trail"].set_data(tool_desired[0, :k + 1],
                                                           tool_desired[1, :k + 1])
            self.artists[f"{name}_pose"].set_data(*_pose(result.q[:, k], arm))
            self.artists[f"{name}_desired_pose"].set_data(
                *_pose(result.q_desired[:, k], arm))
        self.clock.set_text(f"t = {result.t[k]:5.2f} s")
        return [*self.artists.values(), self.clock]

    def freeze_layout(self):
        """Lay the figure out once; the frames then skip the layout engine.

        Constrained layout would otherwise run on every frame, and it costs
        more than drawing the frame.
        """
        self.fig.canvas.draw()
        self.fig.set_layout_engine("none")


def arm_animation(result, fps=DEFAULT_FPS):
    """The run as a :class:`matplotlib.animation.FuncAnimation`.

    Parameters
    ----------
    result : SimulationResult
    fps : float
        Frames per simulated second (and per second of playback).

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Show it in a notebook with ``.to_jshtml()``, or save it with
        ``.save("arm.gif", writer="pillow")`` (:func:`save_arm_gif` is
        faster).  Its figure is ``anim._fig``; ``anim.stage.artists`` are
        the moving lines.
    """
    from matplotlib.animation import FuncAnimation

    stage = _Stage(result)
    frames = frame_indices(result.t, fps)
    stage.draw(frames[0])
    stage.freeze_layout()
    animation = FuncAnimation(stage.fig, stage.draw, frames=frames,
                              interval=1000.0 / fps, blit=False, repeat=True)
    animation.stage = stage
    return animation


def save_arm_gif(result, path, fps=DEFAULT_FPS, dpi=80):
    """Write the animation of `result` to `path` as a GIF (Pillow), atomically.

    Parameters
    ----------
    result : SimulationResult
    path : str or Path
    fps : float
        Frames per simulated second.
    dpi : float
        Resolution [dots per inch]; the figure is 9 x 4.6 inches.

    Returns
    -------
    int
        The number of frames written.
    """
    import matplotlib.pyplot as plt

    stage = _Stage(result, dpi=dpi)
    frames = frame_indices(result.t, fps)
    writer = GifWriter(fps=fps)
    try:
        stage.draw(frames[0])
        stage.freeze_layout()
        # Blitting: the axes, ticks and labels are drawn once; each frame
        # restores that background and draws only the moving lines.
        moving = stage.draw(frames[0])
        for artist in moving:
            artist.set_animated(True)
        canvas = stage.fig.canvas
        canvas.draw()
        background = canvas.copy_from_bbox(stage.fig.bbox)
        with atomic_path(path) as tmp, writer.saving(stage.fig, tmp, dpi):
            for k in frames:
                canvas.restore_region(background)
                for artist in stage.draw(k):
                    stage.fig.draw_artist(artist)
                writer.grab_frame()
    finally:
        plt.close(stage.fig)
    return len(frames)


class GifWriter(AbstractMovieWriter):
    """A matplotlib movie writer: the canvas as it stands, to a GIF by Pillow.

    Unlike :class:`matplotlib.animation.PillowWriter` it does not redraw
    the figure in :meth:`grab_frame` (so blitted frames cost little), and
    it names the format, so the output file may have any name.  Use it as
    any writer: ``with writer.saving(fig, path, dpi): ... writer.grab_frame()``,
    or ``FuncAnimation.save(path, writer=GifWriter(fps=10))``.
    """

    def setup(self, fig, outfile, dpi=None):
        super().setup(fig, outfile, dpi=dpi)
        self._images = []

    def grab_frame(self, **savefig_kwargs):
        from PIL import Image

        pixels = np.asarray(self.fig.canvas.buffer_rgba())
        self._images.append(Image.fromarray(pixels[..., :3].copy(), "RGB"))

    def finish(self):
        first, *rest = self._images
        first.save(self.outfile, format="GIF", save_all=True, append_images=rest,
                   duration=round(1000 / self.fps), loop=0)
