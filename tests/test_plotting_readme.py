"""The README's picture is what ``docs/make_readme_figure.py`` draws today.

Three checks, from the most to the least portable:

1. the size in pixels (figure size times the one DPI): the same everywhere;
2. the fingerprint of what the figure shows (texts, curves rounded to four
   significant digits), stored in the PNG: the same on any machine and any
   matplotlib, because it is computed from the figure's artists, not from
   its pixels; a difference of 1e-13 rad between two machines'
   simulations does not change it;
3. the pixels, where the matplotlib and FreeType that drew the committed
   file are the ones installed (text rendering belongs to them): at most a
   few anti-aliased pixels may differ.

When one fails, run ``python docs/make_readme_figure.py`` and commit the PNG.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "docs" / "make_readme_figure.py"
REGENERATE = "run `python docs/make_readme_figure.py` and commit docs/images/pid_summary.png"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("make_readme_figure", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def committed(script):
    assert script.OUTPUT.is_file(), f"no {script.OUTPUT.relative_to(ROOT)}: {REGENERATE}"
    with Image.open(script.OUTPUT) as image:
        return {"size": image.size, "info": dict(image.info),
                "pixels": np.asarray(image.convert("RGB")).astype(np.int16)}


@pytest.fixture(scope="module")
def fresh(script):
    return script.figure()


def test_the_readme_shows_the_picture(script):
    assert script.OUTPUT == ROOT / "docs" / "images" / "pid_summary.png"


def test_size_in_pixels_is_the_scripts(committed, fresh):
    width, height = fresh.get_size_inches() * 100
    assert committed["size"] == (round(width), round(height)), REGENERATE


def test_content_is_the_scripts(script, committed, fresh):
    assert committed["info"].get("Fingerprint") == script.fingerprint(fresh), REGENERATE


def test_the_fingerprint_sees_a_real_change_and_not_round_off(script, fresh):
    before = script.fingerprint(fresh)
    line = fresh.axes[0].get_lines()[0]
    y = np.asarray(line.get_ydata(), float)
    line.set_ydata(y * (1 + 1e-12))                  # round-off between machines
    assert script.fingerprint(fresh) == before
    line.set_ydata(y * 1.01)                         # a different run
    assert script.fingerprint(fresh) != before
    line.set_ydata(y)
    title = fresh.axes[0].get_title()
    fresh.axes[0].set_title("something else")
    assert script.fingerprint(fresh) != before
    fresh.axes[0].set_title(title)
    assert script.fingerprint(fresh) == before


def test_pixels_are_the_scripts(script, committed, tmp_path):
    drawn_by = committed["info"].get("Renderer")
    if drawn_by != script.renderer():
        pytest.skip(f"the PNG was drawn by {drawn_by}, this is {script.renderer()}: "
                    "text renders differently, so only size and content are compared")
    path = script.make(tmp_path / "pid_summary.png")
    with Image.open(path) as image:
        pixels = np.asarray(image.convert("RGB")).astype(np.int16)
    assert pixels.shape == committed["pixels"].shape, REGENERATE
    difference = np.abs(pixels - committed["pixels"]).max(axis=2)
    assert np.mean(difference > 24) < 1e-3, REGENERATE
    assert difference.mean() < 0.5, REGENERATE
