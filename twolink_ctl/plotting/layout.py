"""A layout engine for grids of axes that measures a few texts, not every artist.

matplotlib's constrained layout finds each axes' margins by measuring every
artist twice (tick labels included), and ``savefig`` then draws the figure
once more without output before the real draw: for the figures of a run,
the layout costs more than the drawing.  :class:`MarginLayout` measures
only what sets a margin, once:

================  ===========================================================
margin            what sets it
================  ===========================================================
left              the y label, and the widest y tick label (the strings the
                  axis' locator and formatter give, measured as text)
right             a legend placed to the right of the axes; the y label and
                  tick labels of an axes that has them on the right (a
                  colorbar in a column of its own)
top               the axes title (its lines), a y offset text ("1e-5"), and
                  for the top row the figure's title
bottom            the x tick labels and x label (when shown), a legend
                  placed below the axes, and for the bottom row a figure
                  legend at the foot of the page (:func:`figure_legend_below`)
================  ===========================================================

and places the grid of axes with those margins, column by column and row
by row (width and height ratios kept).  It suits the figures here:
rectangular grids of 2-D axes with legends to the right, below, or
inside; 3-D axes keep matplotlib's layouts, and a colorbar takes a column
of the grid (``fig.colorbar(mappable, cax=ax)``).

:func:`~.style.save_figure` runs the engine once and writes the figure
without a layout engine, so ``savefig`` skips its extra draw; the engine
still runs at every draw of a figure shown on screen.
"""

from __future__ import annotations

import matplotlib
from matplotlib.layout_engine import LayoutEngine
from matplotlib.legend import Legend

__all__ = ["MarginLayout", "set_suptitle", "figure_legend_below"]

#: Space kept between neighbouring pieces and at the figure's edge [points].
PAD = 4.0


class MarginLayout(LayoutEngine):
    """Place a figure's grid of axes by measuring their labels, legends and titles.

    Parameters
    ----------
    pad : float
        Space between pieces and at the figure's edge [points].
    """

    _adjust_compatible = False
    _colorbar_gridspec = False

    def __init__(self, pad=PAD, **kwargs):
        super().__init__(**kwargs)
        self._params = {"pad": pad}
        self.suptitle = None
        self.footers = []

    def set(self, *, pad=None):
        if pad is not None:
            self._params["pad"] = pad

    def execute(self, fig):
        if not hasattr(fig.canvas, "get_renderer"):  # a canvas that does not measure text
            return
        grid = _grid(fig)
        if grid is None:
            return
        # A legend's size does not depend on where its axes are: measured once.
        legends = {}
        # Twice: tick labels depend on the axes' size (a longer axis gets more
        # ticks, with more digits), and a legend's distance from its axes on
        # the axes' width, both of which the first placement changes.
        for _ in range(2):
            self._place(fig, *grid, legends)

    def _place(self, fig, gridspec, placed, legends):
        """Place the axes of `placed` on `gridspec`; `legends` keeps legend sizes."""
        renderer = fig.canvas.get_renderer()
        to_inches = 1.0 / fig.dpi
        pad = self._params["pad"] / 72.0
        nrows, ncols = gridspec.get_geometry()
        left, right = [0.0] * ncols, [0.0] * ncols
        top, bottom = [0.0] * nrows, [0.0] * nrows
        for ax, rows, cols in placed:
            need = _margins(ax, renderer, legends)
            left[cols.start] = max(left[cols.start], need["left"] * to_inches)
            right[cols.stop - 1] = max(right[cols.stop - 1], need["right"] * to_inches)
            top[rows.start] = max(top[rows.start], need["top"] * to_inches)
            bottom[rows.stop - 1] = max(bottom[rows.stop - 1], need["bottom"] * to_inches)
        width, height = fig.get_size_inches()
        head = 0.0
        if self.suptitle is not None and self.suptitle.get_text():
            head = self.suptitle.get_window_extent(renderer).height * to_inches + pad
            self.suptitle.set_y(1.0 - (pad / 2) / height)
            self.suptitle.set_verticalalignment("top")
        elif getattr(fig, "get_suptitle", lambda: "")():
            # A title given by fig.suptitle() directly: matplotlib puts its
            # top at 98 % of the height, in the figure title's font size.
            scratch = _scratch(fig)
            scratch.set_fontsize(matplotlib.rcParams["figure.titlesize"])
            scratch.set_text(fig.get_suptitle())
            head = scratch.get_window_extent(renderer).height * to_inches + 0.02 * height
        # Figure legends at the foot of the page (figure_legend_below).
        for legend in self.footers:
            if legend.get_visible():
                size = legends.get(id(legend))
                if size is None:
                    box = legend.get_window_extent(renderer)
                    size = legends[id(legend)] = (box.width, box.height)
                bottom[-1] += size[1] * to_inches + pad
        xs = _spans(width, left, right, gridspec.get_width_ratios(), pad, 0.0)
        ys = _spans(height, top, bottom, gridspec.get_height_ratios(), pad, head)
        for ax, rows, cols in placed:
            x0, x1 = xs[cols.start][0], xs[cols.stop - 1][1]
            y0, y1 = ys[rows.start][0], ys[rows.stop - 1][1]
            # ys run from the top of the page down; positions from the bottom up.
            ax.set_position((x0 / width, 1 - y1 / height, (x1 - x0) / width,
                             (y1 - y0) / height))


def _grid(fig):
    """``(gridspec, [(axes, rows, columns), ...])`` of a figure, or None."""
    placed, gridspec = [], None
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if spec is None or ax.name == "3d":
            return None
        if gridspec is None:
            gridspec = spec.get_gridspec()
        elif spec.get_gridspec() is not gridspec:
            return None
        placed.append((ax, spec.rowspan, spec.colspan))
    return (gridspec, placed) if placed else None


def _spans(total, before, after, ratios, pad, head):
    """Start and end [inches] of each cell along one direction of the grid.

    `before` and `after` are the margins each cell needs on its two sides;
    `head` is extra room before the first cell (the figure title).  Cells
    are `pad` from the page's edges and twice that from each other.
    """
    ratios = list(ratios) if ratios is not None else [1.0] * len(before)
    gaps = pad + 2 * pad * (len(before) - 1)
    free = total - head - gaps - sum(before) - sum(after)
    scale = max(free, 0.1 * total) / sum(ratios)
    spans, at = [], head + pad / 2
    for b, a, ratio in zip(before, after, ratios):
        start = at + b
        end = start + ratio * scale
        spans.append((start, end))
        at = end + a + 2 * pad
    return spans


def _text_height(text, renderer):
    if not text.get_visible() or not text.get_text():
        return 0.0
    return text.get_window_extent(renderer).height


def _tick_labels(axis):
    """The tick label strings `axis` will show (major and minor), and its major formatter.

    From the axis' locators and formatters, as the axis will draw them.
    """
    low, high = sorted(axis.get_view_interval())
    strings = []
    for locator, formatter in ((axis.get_major_locator(), axis.get_major_formatter()),
                               (axis.get_minor_locator(), axis.get_minor_formatter())):
        locs = [loc for loc in locator() if low <= loc <= high]
        strings += formatter.format_ticks(locs) if locs else []
    return strings, axis.get_major_formatter()


def _labels_shown(axis, side):
    """Whether `axis` shows its tick labels on `side` (``"labelleft"``, ``"labelbottom"``)."""
    get = getattr(axis, "get_tick_params", None)   # matplotlib >= 3.7
    return True if get is None else get(which="major").get(side, True)


def _string_extent(text, string, renderer):
    """Width and height [pixels] of `string` in the font of `text`.

    Measured on a scratch copy of `text`, through matplotlib's own cache of
    text metrics, which the draw then finds filled.
    """
    scratch = _scratch(text.figure)
    scratch.set_fontproperties(text.get_fontproperties())
    scratch.set_text(string)
    box = scratch.get_window_extent(renderer)
    return box.width, box.height


def _scratch(fig):
    """One invisible Text per figure, for measuring strings."""
    from matplotlib.text import Text

    scratch = _SCRATCH.get(id(fig))
    if scratch is None or scratch.figure is not fig:
        scratch = Text(0, 0, "")
        scratch.set_figure(fig)
        _SCRATCH.clear()
        _SCRATCH[id(fig)] = scratch
    return scratch


_SCRATCH = {}


def _margins(ax, renderer, legends=None):
    """What one axes needs round it [pixels]: ``left, right, top, bottom``.

    `legends` keeps the size of each legend measured, by ``id``.
    """
    points = renderer.points_to_pixels
    need = {"left": 0.0, "right": 0.0, "top": 0.0, "bottom": 0.0}
    tick = points(3.5 + 3.5)              # tick length plus its pad
    label_pad = points(4.0)
    # y: tick labels and label on the left (on the right for a colorbar).
    side = "right" if ax.yaxis.get_label_position() == "right" else "left"
    strings, formatter = _tick_labels(ax.yaxis)
    sample = ax.yaxis.get_major_ticks(1)[0].label1
    if _labels_shown(ax.yaxis, f"label{side}") and any(strings):
        extents = [_string_extent(sample, s, renderer) for s in strings if s]
        need[side] += max(w for w, _ in extents) + tick
        # The top label is centred on the axes' edge: half of it sticks out.
        need["top"] = max(need["top"], max(h for _, h in extents) / 2)
    if ax.yaxis.label.get_visible() and ax.yaxis.label.get_text():
        need[side] += ax.yaxis.label.get_window_extent(renderer).width + label_pad
    offset = formatter.get_offset() if hasattr(formatter, "get_offset") else ""
    if offset:
        need["top"] += _string_extent(ax.yaxis.offsetText, offset, renderer)[1] + label_pad
    # x: tick labels and label below.
    if _labels_shown(ax.xaxis, "labelbottom"):
        strings, _ = _tick_labels(ax.xaxis)
        sample = ax.xaxis.get_major_ticks(1)[0].label1
        if any(strings):
            extents = [_string_extent(sample, s, renderer) for s in strings if s]
            need["bottom"] += max(h for _, h in extents) + tick
            # The last label is centred on the axes' right edge.
            need["right"] = max(need["right"], max(w for w, _ in extents) / 2)
        if ax.xaxis.label.get_text():
            need["bottom"] += _text_height(ax.xaxis.label, renderer) + label_pad
    # The title above.
    if ax.title.get_text():
        need["top"] += _text_height(ax.title, renderer) + points(6.0)
    # A legend outside: to the right, or below.
    for child in ax.get_children():
        if isinstance(child, Legend) and child.get_visible():
            _legend_margin(ax, child, renderer, need, {} if legends is None else legends)
    return need


def _legend_margin(ax, legend, renderer, need, sizes):
    frame = ax.get_window_extent(renderer)
    anchor = legend.get_bbox_to_anchor()
    right, below = anchor.x0 >= frame.x1 - 1, anchor.y1 <= frame.y0 + 1
    if not (right or below):               # inside the axes: no margin
        return
    size = sizes.get(id(legend))
    if size is None:
        box = legend.get_window_extent(renderer)
        size = sizes[id(legend)] = (box.width, box.height)
    if right:
        need["right"] = max(need["right"], size[0] + (anchor.x0 - frame.x1)
                            + renderer.points_to_pixels(4.0))
    else:                                  # below the axes, under the x label
        drop = frame.y0 - anchor.y1
        need["bottom"] = max(need["bottom"], drop + size[1]
                             + renderer.points_to_pixels(4.0))


def set_suptitle(fig, text, **kwargs):
    """``fig.suptitle(text)``, and tell a :class:`MarginLayout` to make room for it."""
    title = fig.suptitle(text, **kwargs)
    engine = fig.get_layout_engine()
    if isinstance(engine, MarginLayout):
        engine.suptitle = title
    return title


def figure_legend_below(fig, **kwargs):
    """A legend for the whole figure at the foot of the page, below every axes.

    ``fig.legend(loc="lower center", ...)``; a :class:`MarginLayout` makes
    room for it under the bottom row.
    """
    legend = fig.legend(loc="lower center", **kwargs)
    engine = fig.get_layout_engine()
    if isinstance(engine, MarginLayout):
        engine.footers.append(legend)
    return legend
