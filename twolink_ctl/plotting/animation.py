"""The arm moving: a stick-figure animation of a simulation run.

Left, the whole arm in its vertical plane (base at the origin, gravity
along -y), with the pose the reference asks for drawn dashed behind it;
right, a close-up of the tool, where the real and desired tool trails can
be told apart (the tool moves a few centimetres, the arm is 2 m long).

Frames are taken from the run's own samples at a reduced rate (10 frames
per simulated second by default), so the GIF plays in real time.  A long
run gets at most :data:`MAX_FRAMES` frames (a minute of playback): its GIF
then plays faster than real time, and the clock in the corner says how
much.  Frames are written to the file one by one as they are drawn
(:class:`GifWriter`), so memory does not grow with the length of the run.

Examples
--------
>>> import tempfile, pathlib
>>> import twolink_ctl as tc
>>> from twolink_ctl.plotting.animation import frame_indices, save_arm_gif
>>> result = tc.simulate("ct", tf=3.0, samples=301)
>>> frames = frame_indices(result.t, fps=10)   # sample k at t = k / 100 s
>>> len(frames), frames[:4].tolist()
(31, [0, 10, 20, 30])
>>> with tempfile.TemporaryDirectory() as folder:
...     save_arm_gif(result, pathlib.Path(folder) / "ct_arm.gif")
31
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.animation import AbstractMovieWriter

from ..dynamics import elbow_position, tool_position
from ..files import atomic_path
from .style import (DESIRED_STYLE, DPI, TOOL_STYLE, figure_title, new_figure,
                    sparse_ticks)

__all__ = ["arm_animation", "save_arm_gif", "frame_indices", "GifWriter", "DEFAULT_FPS",
           "MIN_FRAMES", "MAX_FRAMES", "playback_speed"]

#: Frames per simulated second: smooth enough to follow the arm, few
#: enough that a 10 s run renders in a few seconds.
DEFAULT_FPS = 10

#: A run too short for this many frames at `fps` (one that diverged at
#: once) is shown in slow motion, on this many of its samples.
MIN_FRAMES = 20

#: At most this many frames (a minute at :data:`DEFAULT_FPS`): a longer run
#: is shown faster than real time, which bounds the time to render it and
#: the size of the file.
MAX_FRAMES = 600

#: At most this many points of a tool trail are drawn per frame.
TRAIL_POINTS = 3000

#: The figure of the animation [inches]; at :data:`~.style.DPI` a GIF of
#: 1000 x 540 pixels.
FIGURE_SIZE = (10.0, 5.4)

_LINK_STYLE = {"color": "#333333", "linewidth": 5.0, "solid_capstyle": "round",
               "marker": "o", "markersize": 8, "markerfacecolor": "white",
               "markeredgecolor": "#333333", "markeredgewidth": 1.5, "zorder": 4}
_DESIRED_POSE_STYLE = {"color": "0.55", "linewidth": 1.8, "linestyle": (0, (4, 2)),
                       "zorder": 3}

#: Font sizes [points]: at 100 dpi, a 12-point label is 17 pixels tall.
_FONTS = {"font.size": 12, "axes.titlesize": 13, "axes.labelsize": 12,
          "xtick.labelsize": 11, "ytick.labelsize": 11, "legend.fontsize": 11,
          "figure.titlesize": 14}


def frame_indices(t, fps=DEFAULT_FPS, max_frames=MAX_FRAMES):
    """Indices of the samples shown, about `fps` per second of `t` [s].

    Always includes the first and the last sample; a run that would get
    fewer than :data:`MIN_FRAMES` frames gets that many (or all its
    samples), shown in slow motion; one that would get more than
    `max_frames` gets `max_frames`, evenly spread in time.
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return np.arange(len(t))
    duration = t[-1] - t[0]
    if duration * fps < MIN_FRAMES:
        return np.unique(np.linspace(0, len(t) - 1, min(len(t), MIN_FRAMES)).round().astype(int))
    if duration * fps + 1 > max_frames:
        wanted = np.linspace(t[0], t[-1], max_frames)[:-1]
    else:
        wanted = np.arange(t[0], t[-1], 1.0 / fps)
    after = np.searchsorted(t, wanted).clip(1, len(t) - 1)
    before = after - 1
    nearest = np.where(wanted - t[before] <= t[after] - wanted, before, after)
    return np.unique(np.append(nearest, len(t) - 1))


def playback_speed(t, fps=DEFAULT_FPS, max_frames=MAX_FRAMES):
    """Simulated seconds per second of playback that the frame cap imposes.

    1.0 (real time) unless the run is longer than `max_frames` frames at
    `fps`; then the GIF runs that many times faster than the arm did.

    >>> playback_speed([0.0, 120.0], fps=10, max_frames=601)
    2.0
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 2 or (t[-1] - t[0]) * fps + 1 <= max_frames:
        return 1.0
    return float(t[-1] - t[0]) / ((max_frames - 1) / fps)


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
        The time stamp (with the playback speed when it is not real time).
    """

    def __init__(self, result, speed=1.0):
        import matplotlib

        with matplotlib.rc_context(_FONTS):
            self._build(result, speed)

    def _build(self, result, speed):
        self.result, self.speed = result, speed
        arm = result.scenario.arm
        tool, tool_desired = result.tool, result.tool_desired
        self.tool, self.tool_desired = tool, tool_desired

        fig, (whole, close) = new_figure(1, 2, size=FIGURE_SIZE, width_ratios=(1.1, 1.0))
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
            ax.set_title(title)
            ax.grid(True, alpha=0.35)
            sparse_ticks(ax.xaxis, 4)
        whole.set_aspect("equal")
        whole.plot([0.0], [0.0], marker="^", markersize=14, color="#333333", zorder=5)

        artists = {}
        for name, ax in (("whole", whole), ("close", close)):
            artists[f"{name}_desired_trail"], = ax.plot([], [], label="desired tool path",
                                                        **DESIRED_STYLE)
            artists[f"{name}_trail"], = ax.plot([], [], label="real tool path", **TOOL_STYLE)
            artists[f"{name}_desired_pose"], = ax.plot([], [], label="desired pose",
                                                       **_DESIRED_POSE_STYLE)
            artists[f"{name}_pose"], = ax.plot([], [], label="arm", **_LINK_STYLE)
        close.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        clock = whole.text(0.03, 0.96, "", transform=whole.transAxes, va="top",
                           fontsize=13, family="monospace",
                           bbox={"facecolor": "white", "edgecolor": "0.7", "alpha": 0.9})
        fig.suptitle(figure_title("Two-link arm", result))
        self.fig, self.artists, self.clock = fig, artists, clock

    def draw(self, k):
        """Show sample `k`; return the artists that changed."""
        result, arm = self.result, self.result.scenario.arm
        trail = self._trail(k)
        for name in ("whole", "close"):
            self.artists[f"{name}_trail"].set_data(*self.tool[:, trail])
            self.artists[f"{name}_desired_trail"].set_data(*self.tool_desired[:, trail])
            self.artists[f"{name}_pose"].set_data(*_pose(result.q[:, k], arm))
            self.artists[f"{name}_desired_pose"].set_data(
                *_pose(result.q_desired[:, k], arm))
        text = f"t = {result.t[k]:5.2f} s"
        if self.speed != 1.0:
            text += f"  ({self.speed:.3g}x speed)"
        self.clock.set_text(text)
        return [*self.artists.values(), self.clock]

    def _trail(self, k):
        """Samples 0..k of the tool trails, at most :data:`TRAIL_POINTS` of them.

        A long run's trail, drawn whole at every frame, would make each frame
        cost more than the last; a few thousand points draw the same line.
        """
        step = max(1, len(self.result.t) // TRAIL_POINTS)
        return np.append(np.arange(0, k, step), k)

    def freeze_layout(self):
        """Lay the figure out once; the frames then skip the layout engine.

        Constrained layout would otherwise run on every frame, and it costs
        more than drawing the frame.
        """
        self.fig.canvas.draw()
        self.fig.set_layout_engine("none")


def arm_animation(result, fps=DEFAULT_FPS, max_frames=MAX_FRAMES):
    """The run as a :class:`matplotlib.animation.FuncAnimation`.

    Parameters
    ----------
    result : SimulationResult
    fps : float
        Frames per simulated second (and per second of playback).
    max_frames : int
        At most this many frames (:func:`frame_indices`).

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Show it in a notebook with ``.to_jshtml()``, or save it with
        ``.save("arm.gif", writer=GifWriter(fps=10))`` (:func:`save_arm_gif`
        is faster).  ``anim.stage.fig`` is its figure; ``anim.stage.artists``
        are the moving lines.
    """
    from matplotlib.animation import FuncAnimation

    frames = frame_indices(result.t, fps, max_frames)
    stage = _Stage(result, playback_speed(result.t, fps, max_frames))
    stage.draw(frames[0])
    stage.freeze_layout()
    animation = FuncAnimation(stage.fig, stage.draw, frames=frames,
                              interval=1000.0 / fps, blit=False, repeat=True)
    animation.stage = stage
    return animation


def save_arm_gif(result, path, fps=DEFAULT_FPS, dpi=DPI, max_frames=MAX_FRAMES):
    """Write the animation of `result` to `path` as a GIF, atomically.

    Frames are streamed to the file as they are drawn: memory stays that of
    one frame, however long the run.

    Parameters
    ----------
    result : SimulationResult
    path : str or Path
    fps : float
        Frames per simulated second.
    dpi : float
        Resolution [dots per inch]; the figure is :data:`FIGURE_SIZE` inches.
    max_frames : int
        At most this many frames, :data:`MAX_FRAMES` by default; a longer
        run plays faster than real time.

    Returns
    -------
    int
        The number of frames written.
    """
    frames = frame_indices(result.t, fps, max_frames)
    stage = _Stage(result, playback_speed(result.t, fps, max_frames))
    stage.fig.set_dpi(dpi)
    writer = GifWriter(fps=fps)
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
    return len(frames)


# -- writing GIFs frame by frame ---------------------------------------------------

def _channels(words):
    """``(N, 3)`` red, green, blue of 32-bit RGBA words (as the canvas stores them)."""
    return np.ascontiguousarray(words, dtype=np.uint32).view(np.uint8).reshape(-1, 4)[:, :3]


def _sub_blocks_end(data, at):
    """Index just past the GIF data sub-blocks starting at `at`."""
    while data[at]:
        at += data[at] + 1
    return at + 1


def _image_block(gif):
    """The image of a one-frame GIF: ``(descriptor, colour table, image data)``.

    `gif` is a complete GIF file as Pillow writes it.  The colour table is
    the image's own (local) table or, where it has none, the file's global
    one, so the frame can be placed in another file unchanged.
    """
    packed = gif[10]
    at = 13
    table = b""
    if packed & 0x80:
        size = 3 * 2 ** ((packed & 0x07) + 1)
        table, at = gif[at:at + size], at + size
    while gif[at] == 0x21:                       # extensions: skip
        at = _sub_blocks_end(gif, at + 2)
    if gif[at] != 0x2C:
        raise ValueError("no image descriptor in the GIF Pillow wrote")
    descriptor = bytearray(gif[at:at + 10])
    at += 10
    if descriptor[9] & 0x80:
        size = 3 * 2 ** ((descriptor[9] & 0x07) + 1)
        table, at = gif[at:at + size], at + size
    elif table:
        descriptor[9] |= 0x80 | (packed & 0x07)
    end = _sub_blocks_end(gif, at + 1)           # LZW code size, then sub-blocks
    return descriptor, table, gif[at:end]


class GifWriter(AbstractMovieWriter):
    """A matplotlib movie writer that streams the canvas to a GIF, frame by frame.

    Each :meth:`grab_frame` takes the canvas as it stands (it does not
    redraw the figure, so blitted frames cost little), maps it onto one
    palette of 256 colours (the first frame's most frequent ones: it holds
    every colour of the figure's legend and artists), keeps only the rectangle
    that changed since the previous frame, and appends it to the file.
    Memory holds one frame, never the whole film.  Use it as any writer:
    ``with writer.saving(fig, path, dpi): ... writer.grab_frame()``, or
    ``FuncAnimation.save(path, writer=GifWriter(fps=10))``.

    Attributes
    ----------
    frames : int
        Frames written so far.
    """

    def setup(self, fig, outfile, dpi=None):
        super().setup(fig, outfile, dpi=dpi)
        self._stream = open(outfile, "wb")
        self._previous = self._keys = None
        self.frames = 0

    def _start(self, rgba):
        height, width = rgba.shape[:2]
        # The palette: the first frame's 256 most frequent colours, exactly
        # (white stays white); other colours (anti-aliased edges) go to the
        # nearest of them.
        colours, counts = np.unique(rgba.view(np.uint32)[..., 0], return_counts=True)
        kept = colours[np.argsort(counts, kind="stable")[::-1][:256]]
        order = np.argsort(kept)
        self._keys, self._slots = kept[order], order.astype(np.uint8)
        self._table = np.zeros((256, 3), np.uint8)
        self._table[:len(kept)] = _channels(kept)
        self._delay = round(100 / self.fps).to_bytes(2, "little")
        self._stream.write(b"GIF89a" + width.to_bytes(2, "little")
                           + height.to_bytes(2, "little") + b"\x00\x00\x00")
        # Loop for ever (the NETSCAPE2.0 application extension).
        self._stream.write(b"\x21\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00")

    def _indexed(self, words):
        """The palette index of each pixel (32-bit RGBA words), as an image."""
        from PIL import Image

        colours, inverse = np.unique(words, return_inverse=True)
        at = np.searchsorted(self._keys, colours).clip(0, len(self._keys) - 1)
        exact = self._keys[at] == colours
        index = np.empty(len(colours), np.uint8)
        index[exact] = self._slots[at[exact]]
        if not exact.all():
            others = _channels(colours[~exact]).astype(np.int32)
            distance = ((others[:, None, :] - self._table[None, :, :].astype(np.int32)) ** 2
                        ).sum(axis=2)
            index[~exact] = distance.argmin(axis=1)
        image = Image.fromarray(index[inverse.reshape(-1)].reshape(words.shape), "P")
        image.putpalette(self._table.tobytes())
        return image

    def _changed(self, words):
        """``(top, left, bottom, right)`` of what differs from the previous frame."""
        if self._previous is None:
            return 0, 0, words.shape[0], words.shape[1]
        changed = words != self._previous
        rows = np.flatnonzero(changed.any(axis=1))
        if not rows.size:  # nothing changed: one unchanged pixel keeps the frame count
            return 0, 0, 1, 1
        cols = np.flatnonzero(changed[rows[0]:rows[-1] + 1].any(axis=0))
        return rows[0], cols[0], rows[-1] + 1, cols[-1] + 1

    def grab_frame(self, **savefig_kwargs):
        rgba = np.ascontiguousarray(self.fig.canvas.buffer_rgba())
        if self._keys is None:
            self._start(rgba)
        # One 32-bit word per pixel: comparing frames costs a quarter as much.
        words = rgba.view(np.uint32)[..., 0]
        top, left, bottom, right = self._changed(words)
        self._previous = words.copy()
        encoded = io.BytesIO()
        self._indexed(words[top:bottom, left:right]).save(encoded, format="GIF")
        descriptor, table, data = _image_block(encoded.getvalue())
        descriptor[1:5] = int(left).to_bytes(2, "little") + int(top).to_bytes(2, "little")
        # Graphic control: keep the previous frame under this one (disposal 1).
        self._stream.write(b"\x21\xf9\x04\x04" + self._delay + b"\x00\x00")
        self._stream.write(bytes(descriptor) + table + data)
        self._stream.flush()
        self.frames += 1

    def finish(self):
        try:
            if self.frames:
                self._stream.write(b"\x3b")
        finally:
            self._stream.close()
            self._previous = self._keys = None
