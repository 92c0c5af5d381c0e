"""Draw the picture at the top of the README: ``docs/images/pid_summary.png``.

It is the one-page summary that ``python -m twolink_ctl.simulate --law pid``
writes as ``results/pid_summary.png``: law 4 (PID) on Example 3.4-1, drawn
by :func:`twolink_ctl.plotting.summary_figure`.  The PNG is committed so
that the README shows it on any host; ``tests/test_plotting_readme.py``
fails when it is no longer what this script draws.  Then run, from the
project folder::

    python docs/make_readme_figure.py

and commit the new PNG.

The PNG carries two text chunks that the test reads:

- ``Fingerprint``: a checksum of what the figure shows, independent of how
  it is rendered: every text, and every curve's label, colour, style and
  data rounded to four significant digits (so a difference of 1e-13 rad
  between two machines' simulations does not change it, any real change
  of the figure does);
- ``Renderer``: the matplotlib and FreeType versions that drew it: the
  pixels of text belong to them, so pixels are compared only where they
  are the same.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The committed picture.
OUTPUT = ROOT / "docs" / "images" / "pid_summary.png"

#: The law whose summary page the README shows.
LAW = "pid"

#: Significant digits of the curve data in :func:`fingerprint`.
DIGITS = 4


def renderer():
    """``"matplotlib 3.11.2, FreeType 2.14.3"``: what decides the pixels of text."""
    import matplotlib
    from matplotlib import ft2font

    return f"matplotlib {matplotlib.__version__}, FreeType {ft2font.__freetype_version__}"


def _rounded(values):
    import numpy as np

    values = np.ma.filled(np.ma.asarray(values, dtype=float), np.nan).ravel()
    return np.array2string(values, precision=DIGITS - 1, floatmode="fixed",
                           formatter={"float_kind": lambda v: f"{v:.{DIGITS - 1}e}"},
                           threshold=sys.maxsize, separator=",")


def fingerprint(fig):
    """A SHA-256 of what `fig` shows: its size, texts and curves, not its pixels."""
    from matplotlib.colors import to_hex
    from matplotlib.text import Text

    digest = hashlib.sha256()

    def add(*parts):
        digest.update(("|".join(map(str, parts)) + "\n").encode())

    add("size", *(round(v, 3) for v in fig.get_size_inches()), fig.dpi)
    for text in fig.findobj(Text):
        if text.get_text() and text.get_visible():
            add("text", text.get_text())
    for k, ax in enumerate(fig.axes):
        add("axes", k, ax.get_xscale(), ax.get_yscale())
        for line in ax.get_lines():
            # The colour as hex: matplotlib keeps it as the user gave it ("C0",
            # "#1f77b4" or an RGB tuple), which differs between its versions.
            add("line", line.get_label(), to_hex(line.get_color(), keep_alpha=True),
                line.get_linestyle(), line.get_marker(), _rounded(line.get_xdata()),
                _rounded(line.get_ydata()))
    return digest.hexdigest()


def figure():
    """The README's figure: law 4 on Example 3.4-1, its summary page."""
    import twolink_ctl as tc
    from twolink_ctl import plotting

    return plotting.summary_figure(tc.simulate(LAW))


def make(path=OUTPUT):
    """Draw :func:`figure` into `path` (a PNG) with its fingerprint; return the path."""
    from twolink_ctl import plotting

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = figure()
    plotting.save_figure(fig, path, metadata={
        "Fingerprint": fingerprint(fig), "Renderer": renderer(),
        "Source": "docs/make_readme_figure.py"})
    return path


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    print(f"wrote {make().relative_to(ROOT)}")
