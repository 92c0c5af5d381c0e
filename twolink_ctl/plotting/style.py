"""One look for every figure: the palette, titles, figure making and saving.

Everything a figure of this package shares is defined here once:

- **joints**: joint 1 blue with round markers, joint 2 red with square
  markers (:data:`JOINT_STYLES`), so no figure relies on colour alone; the
  desired signal is a black dashed line (:data:`DESIRED_STYLE`);
- **laws**: a colour and a dash pattern per law (:func:`law_style`): the
  built-in laws have fixed ones (:data:`LAW_STYLES`), any law registered
  later gets the next free entry of :data:`PALETTE`;
- **titles**: :func:`figure_title` names the law and says when the run is
  not Example 3.4-1 (:func:`scenario_note`) and where it stopped early;
- **making and saving**: :func:`new_figure` makes figures with
  matplotlib's object-oriented API (a :class:`~matplotlib.figure.Figure`
  on an Agg canvas, not registered with pyplot, so nothing needs closing
  and no global state is touched; inside :func:`pyplot_figures` they are
  pyplot figures instead, for ``plt.show()``); :func:`save_figure` writes
  atomically at the one resolution :data:`DPI`.

Examples
--------
>>> from twolink_ctl.plotting import style
>>> style.law_style("ct")["color"], style.DPI
('#1f5fa8', 100)
>>> fig, (ax,) = style.new_figure()
>>> type(fig.canvas).__name__
'FigureCanvasAgg'
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import math
import textwrap
import zlib
from pathlib import Path

import matplotlib
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..files import atomic_path
from ..parameters import label
from .formulas import share_mathtext

__all__ = [
    "JOINT_STYLES", "DESIRED_STYLE", "TOOL_STYLE", "PALETTE", "LAW_STYLES", "DPI",
    "law_style", "distinct_styles", "figure_title", "scenario_note", "describe_changes",
    "relevant_changes", "end_time", "new_figure", "new_figure_3d", "pyplot_figures",
    "styled", "save_figure", "sparse_ticks", "log_axis",
    "power_of_ten_label", "legend_outside", "wrap_list", "TIME_LABEL", "PNG_COMPRESSION",
    "checked_figure_names",
]

#: Resolution of every raster figure [dots per inch]: an 8-inch-wide figure
#: is 800 pixels, sharp on a screen and cheap to draw.
DPI = 100

#: Line style of each joint's signal: colour plus marker, never colour alone.
JOINT_STYLES = (
    {"color": "#1f5fa8", "linestyle": "-", "marker": "o"},
    {"color": "#c0392b", "linestyle": "-", "marker": "s"},
)

#: The desired (reference) signal: black, dashed, drawn over the actual one.
DESIRED_STYLE = {"color": "black", "linestyle": (0, (5, 3)), "linewidth": 1.1}

#: The real tool path, in the tool figures and the animation.
TOOL_STYLE = {"color": "#00798c", "linestyle": "-", "linewidth": 1.6}

#: Colours and dash patterns for laws and runs, in the order they are handed
#: out: distinguishable in colour (colour-blind safe) and in dash pattern.
PALETTE = (
    {"color": "#1f5fa8", "linestyle": "-"},
    {"color": "#e07b00", "linestyle": (0, (6, 2))},
    {"color": "#2e8b3a", "linestyle": (0, (6, 2, 1, 2))},
    {"color": "#7b3294", "linestyle": (0, (1, 1.5))},
    {"color": "#00798c", "linestyle": (0, (3, 1, 1, 1, 1, 1))},
    {"color": "#8c510a", "linestyle": (0, (8, 3))},
    {"color": "#d6337a", "linestyle": (0, (2, 2))},
    {"color": "#4d4d4d", "linestyle": (0, (10, 2, 2, 2))},
    {"color": "#66a61e", "linestyle": (0, (4, 1.5, 1, 1.5, 1, 1.5))},
    {"color": "#a6761d", "linestyle": (0, (1, 3))},
)

#: The built-in laws' styles, fixed so every figure shows a law the same way.
LAW_STYLES = {name: PALETTE[k] for k, name in
              enumerate(("ct", "ct-gravity", "pd-gravity", "pid", "pd", "robust", "adaptive"))}

#: zlib level of PNG files: 1 encodes them in about two thirds of the time
#: of matplotlib's 6, for files about 5 % larger.
PNG_COMPRESSION = 1

TIME_LABEL = "time $t$ [s]"
_TITLE_WIDTH = 56  # characters of the first title line, for the narrowest figure
_NOTE_WIDTH = 72   # characters per line of the "not Example 3.4-1" note
_MARKER_SIZE = 4.5
_LINE_WIDTH = 1.5

_PYPLOT = contextvars.ContextVar("twolink_ctl_pyplot_figures", default=False)


# -- laws and runs ---------------------------------------------------------------

def _law_name(law):
    return law if isinstance(law, str) else law.name


def law_style(law):
    """Colour and dash pattern of `law` (a name or a Law), as ``plot`` keywords.

    Built-in laws have fixed styles (:data:`LAW_STYLES`).  A law registered
    later gets the palette entry after the built-in ones by its place in
    :data:`twolink_ctl.LAWS`; a law that is not registered (say, loaded
    from a file) gets one chosen by its name, the same in every figure.

    >>> law_style("pid") == LAW_STYLES["pid"]
    True
    """
    name = _law_name(law)
    if name in LAW_STYLES:
        return dict(LAW_STYLES[name])
    from ..laws import LAWS

    others = [n for n in LAWS if n not in LAW_STYLES]
    extra = PALETTE[len(LAW_STYLES):]
    if name in others:
        return dict(extra[others.index(name) % len(extra)])
    return dict(extra[zlib.crc32(name.encode()) % len(extra)])


def distinct_styles(laws):
    """One style per entry of `laws` (names or Laws), no two alike.

    The first run of each law gets :func:`law_style`; a law that comes
    again, or a law whose style another law already took, gets the next
    palette entry still free, so every curve of a figure can be told apart.

    >>> [s["color"] for s in distinct_styles(["pid", "pid", "ct"])]
    ['#7b3294', '#4d4d4d', '#1f5fa8']
    """
    names = [_law_name(law) for law in laws]
    wanted = [law_style(name) for name in names]
    taken, styles, seen = set(), [None] * len(names), set()
    key = lambda style: (style["color"], str(style["linestyle"]))  # noqa: E731
    # First occurrences keep their law's style wherever it is still free.
    for k, (name, style) in enumerate(zip(names, wanted)):
        if name not in seen and key(style) not in taken:
            styles[k] = style
            taken.add(key(style))
        seen.add(name)
    # Spares: first the entries no built-in law owns, then the others.
    order = PALETTE[len(LAW_STYLES):] + PALETTE[:len(LAW_STYLES)]
    spare = (dict(s) for s in order if key(s) not in taken)
    for k in range(len(names)):
        if styles[k] is None:
            styles[k] = next(spare, dict(PALETTE[k % len(PALETTE)]))
    return styles


# -- what a title says -----------------------------------------------------------

#: Units of the model-file keys, for the "not Example 3.4-1" note.
_UNITS = {"m1": "kg", "m2": "kg", "a1": "m", "a2": "m", "g": "m/s²", "payload": "kg",
          "q": "rad", "dq": "rad/s", "amplitude": "rad", "period": "s", "start": "rad",
          "end": "rad", "duration": "s", "center": "m", "radius": "m", "tau_max": "N m",
          "viscous": "N m s/rad", "coulomb": "N m"}
_GAIN_SYMBOLS = {"kp": "Kp", "kv": "Kv", "ki": "Ki"}
_STATE_SYMBOLS = {"q": "q(0)", "dq": "dq(0)"}


def relevant_changes(scenario, law=None):
    """What makes `scenario` differ from Example 3.4-1, for a run of `law`.

    :meth:`Scenario.changes` without the solver settings (``simulation.*``:
    how the run is computed, not what is simulated; the time axis shows
    ``tf``) and without the gains `law` does not use (Ki for a law without
    integral action).  Returns ``{model-file key: value}``.

    >>> import twolink_ctl as tc
    >>> relevant_changes(tc.Scenario(ki=2000.0, tf=2.0), "pid")
    {'gains.ki': 2000.0}
    >>> relevant_changes(tc.Scenario(ki=2000.0), "ct")
    {}
    """
    gains = None
    if law is not None:
        from ..laws import get_law

        gains = getattr(get_law(law), "gain_names", None)
    changes = {}
    for key, value in scenario.changes().items():
        section, _, name = key.partition(".")
        if section == "simulation":
            continue
        if section == "gains" and gains is not None and name not in gains:
            continue
        changes[key] = value
    return changes


def _value_text(value):
    if isinstance(value, bool) or value is None:
        return str(value).lower()
    if isinstance(value, (int, float)):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_value_text(v) for v in value) + ")"
    return str(value)


def describe_changes(changes):
    """``{"gains.ki": 2000.0, "model.m2": 1.5}`` as ``"Ki = 2000, model m2 = 1.5 kg"``.

    >>> describe_changes({"arm.m2": 1.5, "trajectory.kind": "quintic"})
    'm2 = 1.5 kg, trajectory quintic'
    """
    parts = []
    for key, value in changes.items():
        section, _, name = key.partition(".")
        unit = _UNITS.get(name, "")
        text = _value_text(value) + (f" {unit}" if unit else "")
        if section == "gains":
            parts.append(f"{_GAIN_SYMBOLS.get(name, name)} = {text}")
        elif section == "arm":
            parts.append(f"{name} = {text}")
        elif section == "model":
            parts.append(f"model {name} = {text}")
        elif section == "initial_state":
            parts.append(f"{_STATE_SYMBOLS.get(name, name)} = {text}")
        elif section == "trajectory" and name == "kind":
            parts.append(f"trajectory {value}")
        elif section in ("trajectory", "actuators"):
            parts.append(f"{name} = {text}")
        elif section == "controller":   # a digital controller: T = 0.01 s, delay = 1 sample
            if value or name != "compute_delay":
                parts.append(label(name, value))
        else:
            parts.append(f"{key} = {text}")
    return ", ".join(parts)


def wrap_list(text, width=None):
    """Lines of at most about `width` characters, broken only after a comma of `text`.

    Commas inside parentheses (a vector value) do not count, so no
    ``"key = value"`` is split.

    >>> wrap_list("not Example 3.4-1: Kp = 400, center = (1.2, 0.3) m, Ki = 9", 35)
    ['not Example 3.4-1: Kp = 400,', 'center = (1.2, 0.3) m, Ki = 9']
    """
    width = _NOTE_WIDTH if width is None else width
    pieces, depth, start = [], 0, 0
    for k, char in enumerate(text):
        depth += {"(": 1, ")": -1}.get(char, 0)
        if char == "," and depth == 0:
            pieces.append(text[start:k + 1])
            start = k + 1
    pieces.append(text[start:])
    lines = [""]
    for piece in pieces:
        if lines[-1] and len(lines[-1]) + len(piece) > width:
            lines.append(piece.strip())
        else:
            lines[-1] = (lines[-1] + piece) if lines[-1] else piece.strip()
    return [line.rstrip() for line in lines if line.strip()]


def scenario_note(scenario, law=None):
    """``"not Example 3.4-1: Ki = 2000"``, or ``""`` for Lewis's own scenario.

    >>> import twolink_ctl as tc
    >>> scenario_note(tc.Scenario(ki=2000.0), "pid")
    'not Example 3.4-1: Ki = 2000'
    >>> scenario_note(tc.Scenario(), "pid")
    ''
    """
    changes = relevant_changes(scenario, law)
    return f"not Example 3.4-1: {describe_changes(changes)}" if changes else ""


def end_time(result):
    """The last time [s] worth showing: `tf`, or where the run stopped."""
    if getattr(result, "diverged", False) and result.diverged_at:
        return result.diverged_at
    if getattr(result, "status", "ok") == "stopped" and len(result.t):
        return float(result.t[-1])
    return result.scenario.tf


def _stop_note(result):
    if result.diverged:
        return f"diverged at t = {result.diverged_at:.3g} s: run stopped there"
    if getattr(result, "status", "ok") == "stopped" and len(result.t):
        reason = (getattr(result, "stop_reason", None) or "stopped").split(":")[0]
        return f"stopped at t = {result.t[-1]:.3g} s: {reason}"
    if getattr(result, "status", "ok") == "unstable":
        return "unstable: its error grows over the run's last cycles"
    return ""


def figure_title(what, result):
    """``"<what>, law <name> (<title>)"``, what differs from Example 3.4-1, the stop.

    >>> import twolink_ctl as tc
    >>> figure_title("Joint angles", tc.simulate("ct", tf=0.1, samples=2))
    'Joint angles, law ct (computed torque)'
    >>> figure_title("Joint angles", tc.simulate("pid", tf=0.1, samples=2, ki=2000))
    'Joint angles, law pid (PID + gravity)\\nnot Example 3.4-1: Ki = 2000'
    """
    law = f"law {result.law.name} ({result.law.title})"
    # One line while it fits the narrowest figure here, else two.
    lines = [f"{what}, {law}" if len(what) + len(law) <= _TITLE_WIDTH else f"{what}\n{law}"]
    note = scenario_note(result.scenario, result.law)
    if note:
        lines += wrap_list(note)
    stop = _stop_note(result)
    if stop:
        lines += textwrap.wrap(stop, _NOTE_WIDTH)
    return "\n".join(lines)


# -- making figures ----------------------------------------------------------------

def _rc():
    """Settings of every figure here: grid, font sizes, line and marker sizes."""
    return {
        "axes.grid": True, "grid.alpha": 0.35, "grid.linewidth": 0.6,
        "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9,
        "xtick.labelsize": 9, "ytick.labelsize": 9, "figure.titlesize": 12,
        "legend.framealpha": 0.9, "lines.linewidth": _LINE_WIDTH,
        "lines.markersize": _MARKER_SIZE, "axes.formatter.useoffset": False,
        "axes.formatter.limits": (-3, 4), "savefig.dpi": DPI, "figure.dpi": DPI,
        # A fixed title height: matplotlib otherwise measures every tick label
        # at every draw to see whether the title must move up.
        "axes.titley": 1.0,
    }


def styled(make_figure):
    """Run a figure function under the package's settings (:func:`_rc`).

    Titles, legends and lines read the settings when they are made, so the
    whole function runs inside them, not only the figure's creation.
    """
    @functools.wraps(make_figure)
    def run_styled(*args, **kwargs):
        with matplotlib.rc_context(_rc()):
            return make_figure(*args, **kwargs)
    return run_styled


@contextlib.contextmanager
def pyplot_figures():
    """Inside the block, figures are made by pyplot, so ``plt.show()`` shows them.

    Outside it they are plain :class:`~matplotlib.figure.Figure` objects on
    an Agg canvas: cheaper, registered nowhere, and never left open.
    """
    token = _PYPLOT.set(True)
    try:
        yield
    finally:
        _PYPLOT.reset(token)


def _blank_figure(size, layout):
    if _PYPLOT.get():
        import matplotlib.pyplot as plt

        return plt.figure(figsize=size, layout=layout)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def new_figure(nrows=1, ncols=1, size=(8.0, 4.4), layout="constrained", **subplots):
    """A figure with a grid of axes, and the engine that lays it out.

    Parameters
    ----------
    nrows, ncols : int
    size : (float, float)
        Width and height [inches].
    layout : str or None
        The ``layout`` argument of :class:`~matplotlib.figure.Figure`:
        matplotlib's constrained layout by default, which keeps labels,
        legends outside the axes, the figure's title and a figure legend
        placed ``loc="outside ..."`` on the page.
    subplots
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``,
        ``width_ratios``, ...).

    Returns
    -------
    (Figure, list of Axes)
        The axes row by row.
    """
    fig = _blank_figure(size, layout)
    axes = fig.subplots(nrows, ncols, squeeze=False, **subplots)
    return fig, list(axes.flat)


def new_figure_3d(size=(7.0, 5.6)):
    """A figure with one 3-D axes, laid out by hand (3-D axes keep their own margin)."""
    fig = _blank_figure(size, None)
    return fig, fig.add_subplot(projection="3d")


def sparse_ticks(axis, nbins):
    """At most `nbins` intervals of round numbers on `axis` (``ax.xaxis``, ...).

    For panels whose tick labels are long ("-0.075") compared with the
    panel: matplotlib's automatic count assumes labels three characters
    wide, and long ones then run into each other.
    """
    axis.set_major_locator(MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10]))


_SUPERSCRIPTS = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075"
                               "\u2076\u2077\u2078\u2079")


def power_of_ten_label(value, position=None):
    """``1e-05`` as ``"10⁻⁵"``, in plain text; ``""`` for a value that is no power of ten.

    Plain Unicode superscripts, not mathtext: a figure with fifteen decades
    would otherwise parse fifteen formulas to label them.

    >>> power_of_ten_label(1e-5), power_of_ten_label(1.0), power_of_ten_label(3e-5)
    ('10⁻⁵', '10⁰', '')
    """
    if not value > 0:
        return ""
    exponent = math.log10(value)
    if abs(exponent - round(exponent)) > 1e-9:
        return ""
    return "10" + str(int(round(exponent))).translate(_SUPERSCRIPTS)


def _minor_label(axis):
    """Minor tick labels "2×10⁻²", "5×10⁻²", while `axis` spans two decades or less."""
    def label(value, position=None):
        low, high = sorted(axis.get_view_interval())
        if not (low > 0 and high / low <= 100.0 and value > 0):
            return ""
        exponent = math.floor(math.log10(value) + 1e-9)
        mantissa = value / 10 ** exponent
        return f"{mantissa:.0f}×" + power_of_ten_label(10.0 ** exponent)
    return label


def log_axis(axis):
    """A logarithmic `axis` (``ax.yaxis``) with at most eight labelled decades.

    Minor ticks at 2 and 5 times each power of ten, labelled only where the
    axis spans two decades or less: matplotlib's default puts eight per
    decade, and over the fifteen decades of exact computed torque's error
    they cost more to draw than the rest of the figure.  The labels are
    :func:`power_of_ten_label`.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator

    if axis is axis.axes.yaxis:
        axis.axes.set_yscale("log")
    else:
        axis.axes.set_xscale("log")
    axis.set_major_locator(LogLocator(numticks=8))
    axis.set_major_formatter(FuncFormatter(power_of_ten_label))
    axis.set_minor_locator(LogLocator(subs=(2.0, 5.0), numticks=8))
    axis.set_minor_formatter(FuncFormatter(_minor_label(axis)))


def legend_outside(ax, where="right", **kwargs):
    """A legend outside the data: to the right of `ax`, or below it.

    Inside the axes it would cover the curves (they oscillate over the
    whole time range); "best" placement is slow with a thousand samples.
    """
    if where == "right":
        kwargs.update(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    elif where == "below":
        from matplotlib.transforms import offset_copy

        # Below the tick labels and the x label, whatever the axes' height.
        below = offset_copy(ax.transAxes, fig=ax.figure, y=-38, units="points")
        kwargs.update(loc="upper center", bbox_to_anchor=(0.5, 0.0),
                      bbox_transform=below, borderaxespad=0.0)
        kwargs.setdefault("ncols", 3)
    else:
        kwargs["loc"] = where
    return ax.legend(**kwargs)


# -- saving -------------------------------------------------------------------------

def checked_figure_names(names, known):
    """`names` as a list, each one of `known`, else a ValueError that lists them.

    >>> checked_figure_names(("a",), {"a": 1, "b": 2})
    ['a']
    """
    names = list(names)
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"unknown figure {unknown[0]!r}; the figures are "
                         f"{', '.join(known)}")
    return names


def save_figure(fig, path, format=None, dpi=DPI, metadata=None):
    """Write `fig` to `path` atomically (temporary name, then rename).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
    format : str, optional
        ``"png"``, ``"pdf"``, ``"svg"``, ...; default: the suffix of `path`.
        Passed to ``savefig`` explicitly, because the temporary name's
        suffix says nothing about the format.
    dpi : float
        Resolution of raster formats [dots per inch], :data:`DPI` by default.
    metadata : dict, optional
        Text to store in the file (PNG text chunks, PDF info, ...), as
        :meth:`matplotlib.figure.Figure.savefig` takes it.

    Returns
    -------
    Path
        `path`.
    """
    path = Path(path)
    format = format or path.suffix.lstrip(".") or "png"
    if not (isinstance(dpi, (int, float)) and math.isfinite(dpi) and dpi > 0):
        raise ValueError(f"dpi must be a positive number, got {dpi!r}")
    extra = {"pil_kwargs": {"compress_level": PNG_COMPRESSION}} if format == "png" else {}
    share_mathtext(fig)
    engine = fig.get_layout_engine()
    if engine is not None:
        # Lay out once, then save without the engine: savefig would
        # otherwise draw the whole figure once more, without output, to lay
        # it out: 1.12 to 1.22 times the CPU for the figures of a run and of
        # its analysis (matplotlib 3.11.2, constrained layout).
        engine.execute(fig)
        fig.set_layout_engine(None)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=format, dpi=dpi, metadata=metadata, **extra)
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
    return path
