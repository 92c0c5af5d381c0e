"""Checks of the three textbook lessons' output, for tests/test_examples.py.

``examples/digital_control.py``, ``robust_control.py`` and
``adaptive_control.py`` print what they computed; each function here takes
one lesson's printed text and checks it against what the theory says.
tests/test_examples.py runs the lessons (``OPTIONS``) and calls these::

    def test_textbook_lessons(runs):
        for name in textbook_lessons.CHECKS:
            text, out = runs[name]
            textbook_lessons.CHECKS[name](text)
            assert_figures(out, textbook_lessons.FIGURES[name])
"""

import re

import numpy as np

NUMBER = r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?"

#: Command-line options that keep each lesson short in the test run.
OPTIONS = {"digital_control": ["--tf", "4"], "robust_control": ["--tf", "4"],
           "adaptive_control": ["--tf", "6"]}

#: The figures each lesson writes.
FIGURES = {"digital_control": ("error_against_period", "pole_magnitude", "below_and_above"),
           "robust_control": ("error_against_rho", "ct_against_robust"),
           "adaptive_control": ("adaptive_against_ct", "no_persistent_excitation")}


def numbers(pattern, text):
    """The numbers captured by `pattern` (which has NUMBERS where they go)."""
    match = re.search(pattern.replace("NUMBERS", rf"((?:{NUMBER}%?(?:, )?)+)"), text)
    assert match, f"no line matches {pattern!r} in:\n{text}"
    return np.array([float(v.rstrip("%")) for v in match.group(1).split(", ")])


def check_digital_control(text):
    """The three limits agree; the hold's cost grows as T; just above the limit diverges."""
    rows = {(law, int(delay)): values.split() for law, delay, values
            in re.findall(r"^   (ct|pid) +([01]) +(.*)$", text, re.M)}
    assert sorted(rows) == [("ct", 0), ("ct", 1), ("pid", 0), ("pid", 1)]
    for (law, _), values in rows.items():
        linear, simulated = float(values[-2]), float(values[-1])
        assert abs(simulated / linear - 1) < 0.01
        if law == "ct":                 # closed form = linearisation
            assert abs(float(values[0]) / linear - 1) < 1e-6
    assert float(rows["ct", 0][0]) == 0.1                     # min(2 Kv/Kp, 2/Kv)
    assert abs(float(rows["ct", 1][0]) - 0.0426159) < 1e-7    # the cubic's root
    for law in ("ct", "pid"):
        slope, = numbers(rf"law {law}: max .*\n   log-log slope over the three shortest "
                         r"periods: NUMBERS", text)
        assert 0.9 < slope < 1.1
    assert re.search(r"T = 0\.9 T_max .*\(ok\)", text)
    assert re.search(r"T = 1\.1 T_max .*\(diverged\)", text)


def check_robust_control(text):
    """rho = 0 is ct; once rho covers |eta| the error is the layer's prediction."""
    rows = [list(map(float, line.split()))
            for line in re.findall(r"^ +\d+ +\S+ +\S+ +\S+ +\S+$", text, re.M)]
    assert [row[0] for row in rows] == [0, 5, 10, 25, 50, 100]
    for rho, measured, predicted, eta, _ in rows:
        if rho > eta:
            assert abs(measured / predicted - 1) < 0.1 and measured <= 0.02
    difference, = numbers(r"largest difference in q NUMBERS rad", text)
    assert difference == 0.0


def check_adaptive_control(text):
    """ct keeps an error, adaptive removes it; V never rises; at rest upright only m1 + m2."""
    ct_error, = numbers(r"ct NUMBERS, adaptive", text)
    adaptive_error, = numbers(r", adaptive NUMBERS\n", text)
    assert ct_error > 0.05 and adaptive_error < 1e-4
    for rise in re.findall(rf"largest step up ({NUMBER}) J", text):
        assert float(rise) <= 1e-12
    total, = numbers(r"but its sum is NUMBERS kg", text)
    assert abs(total - 3.0) < 1e-6


CHECKS = {"digital_control": check_digital_control, "robust_control": check_robust_control,
          "adaptive_control": check_adaptive_control}
