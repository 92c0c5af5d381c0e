"""Every lesson in examples/ runs, headless, and prints what the theory says.

The scripts are started together (each in its own process, as a user runs
them) and each test reads one script's output.  Horizons are shortened
with ``--tf`` where the lesson's numbers do not need the full 10 s.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

#: Command-line options of each lesson in the test run.
OPTIONS = {
    "computed_torque": ["--tf", "6"],
    "dropping_coriolis": ["--tf", "6"],
    "no_feedforward": ["--tf", "6"],
    "pid_and_stability": ["--tf", "8"],
    "block_diagram": ["--tf", "6"],
}

SEVEN_FIGURES = ("angles", "velocities", "phase", "tool_desired", "tool_path",
                 "torques", "errors")

NUMBER = r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?"


def numbers(pattern, text):
    """The numbers captured by `pattern` (which has NUMBERS where they go)."""
    match = re.search(pattern.replace("NUMBERS", rf"((?:{NUMBER}%?(?:, )?)+)"), text)
    assert match, f"no line matches {pattern!r} in:\n{text}"
    return np.array([float(v.rstrip("%")) for v in match.group(1).split(", ")])


def lesson_names():
    return sorted(p.stem for p in EXAMPLES.glob("*.py") if not p.name.startswith("_"))


def test_every_lesson_is_checked():
    assert lesson_names() == sorted(OPTIONS)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Start every lesson at once; ``runs[name]`` waits for one and returns it."""
    env = dict(os.environ, MPLBACKEND="Agg")
    started = {}
    for name in lesson_names():
        out = tmp_path_factory.mktemp(name)
        process = subprocess.Popen(
            [sys.executable, str(EXAMPLES / f"{name}.py"), "--out", str(out),
             *OPTIONS.get(name, [])],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
            cwd=out)
        started[name] = (process, out)
    finished = {}

    class Runs:
        def __getitem__(self, name):
            if name not in finished:
                process, out = started[name]
                stdout, stderr = process.communicate(timeout=240)
                assert process.returncode == 0, f"{name} failed:\n{stderr}"
                assert "Traceback" not in stderr, stderr
                finished[name] = (stdout, out)
            return finished[name]

    yield Runs()
    for process, _ in started.values():
        if process.poll() is None:
            process.kill()
            process.communicate()


def assert_figures(out, names):
    for name in names:
        path = out / f"{name}.png"
        assert path.is_file() and path.stat().st_size > 10_000, path


def test_computed_torque_follows_the_closed_form(runs):
    text, out = runs["computed_torque"]
    assert numbers(r"roots of s\^2 \+ Kv s \+ Kp: NUMBERS", text).tolist() == [-10, -10]
    np.testing.assert_allclose(numbers(r"e\(0\) = \[NUMBERS\] rad", text), [-0.1, 0.1])
    # Exact cancellation: the nonlinear simulation is the linear ODE's
    # solution up to the solver's tolerance (1e-10), not 1e-4 like ode23.
    deviation, = numbers(r"max \|e - closed form\| over \d+ samples: NUMBERS rad", text)
    assert deviation < 1e-9
    seed, = numbers(r"seed's ode23 settings: max \|e - closed form\| = NUMBERS rad", text)
    assert 1e-6 < seed < 1e-3
    assert_figures(out, [f"ct_{n}" for n in SEVEN_FIGURES] + ["ct_summary", "ct_closed_form"])


def test_dropping_coriolis_is_the_filtered_coriolis_acceleration(runs):
    text, out = runs["dropping_coriolis"]
    exact = numbers(r"law ct +max \|e\| per joint over the last half: NUMBERS rad", text)
    without = numbers(r"law ct-gravity +max \|e\| per joint over the last half: NUMBERS rad", text)
    assert exact.max() < 1e-10 and without.min() > 1e-5
    difference = numbers(r"max \|e\(ct-gravity\) - e\(ct\)\| per joint: NUMBERS rad", text)
    bound = numbers(r"bound: max \|M\^-1 V\| / Kp per joint = NUMBERS rad", text)
    assert np.all(difference <= bound)
    # e'' + Kv e' + Kp e = M^-1 V holds exactly; what is left is the
    # filter's linear interpolation between samples, O(dt^2) (measured
    # 1.8e-4 of the difference at dt = 0.01 s, a quarter of it at dt/2).
    relative = numbers(r"relative to the difference itself: NUMBERS", text)
    assert np.all(relative < 1e-3)
    assert_figures(out, [f"ct-gravity_{n}" for n in SEVEN_FIGURES] + ["coriolis_effect"])


def test_no_feedforward_steady_error_matches_the_frequency_response(runs):
    text, out = runs["no_feedforward"]
    w = np.pi
    independent = 0.1 * w**2 / abs(100 - w**2 + 20j * w)          # 8.983e-3 rad
    predicted = numbers(r"steady error amplitude, predicted: NUMBERS rad", text)
    simulated = numbers(r"steady error amplitude, simulated: NUMBERS rad", text)
    np.testing.assert_allclose(predicted, independent, rtol=1e-6)
    # The uncancelled Coriolis acceleration d = M^-1 V moves the error by at
    # most max|d|/Kp (the filter's impulse response t e^-10t is >= 0, so
    # its peak gain is the DC gain 1/Kp): measured 1.0e-5 and 5.0e-4 rad
    # against bounds of 2.9e-4 and 6.7e-4 rad (-0.12 % and -5.6 %).
    bound = numbers(r"bound max \|M\^-1 V\| / Kp = NUMBERS rad", text)
    assert np.all(np.abs(simulated - predicted) <= bound)
    assert np.all(np.abs(simulated - predicted) / predicted < 0.07)
    # With the Coriolis drive included the linear equation is exact, up to
    # the O(dt^2) interpolation of the drive (measured 7.7e-7 rad).
    residual = numbers(r"with M\^-1 V in the forcing, max \|e - linear solution\|: NUMBERS rad",
                       text)
    assert np.all(residual < 5e-6)
    assert_figures(out, [f"pd-gravity_{n}" for n in SEVEN_FIGURES] + ["steady_error"])


def test_pid_limit_three_ways(runs):
    text, out = runs["pid_and_stability"]
    routh, = numbers(r"Routh-Hurwitz: stable iff 0 < Ki < Kp Kv = NUMBERS", text)
    assert routh == 2000
    linearized, = numbers(r"crosses zero at Ki = NUMBERS", text)
    assert abs(linearized - 2000) < 1e-5
    # At rest the error equation is exactly linear: the simulated envelope
    # grows at the worst pole's real part, -0.20677 and +0.19392 1/s.
    for factor, pole in ((0.9, -0.206770), (1.1, 0.193925)):
        line = re.search(rf"Ki = {factor:g} Kp Kv = \d+: e1's envelope grows at ({NUMBER}) 1/s,"
                         rf"\s+the worst pole's real part is ({NUMBER}) 1/s", text)
        rate, worst = float(line.group(1)), float(line.group(2))
        assert worst == pytest.approx(pole, abs=1e-5)
        assert rate == pytest.approx(worst, rel=1e-2)
    below = re.search(r"Ki = 0.9 Kp Kv: error growth .*, (.*)", text).group(1)
    above = re.search(r"Ki = 1.1 Kp Kv: error growth .*, (.*)", text).group(1)
    assert below == "error decays" and above != "error decays"
    for ki in (0, 250, 500):
        line = re.search(rf"^ +{ki} +({NUMBER}), ({NUMBER}) +({NUMBER}), ({NUMBER}) +t >=",
                         text, re.MULTILINE)
        predicted = np.array([float(line.group(1)), float(line.group(2))])
        simulated = np.array([float(line.group(3)), float(line.group(4))])
        s = 1j * np.pi
        independent = 0.1 * np.pi**2 * abs(s / (s**3 + 20 * s**2 + 100 * s + ki))
        np.testing.assert_allclose(predicted, independent, rtol=1e-4)
        # Same Coriolis margin as lesson 3 (measured at most 5.6 %).
        assert np.all(np.abs(simulated - predicted) / predicted < 0.07)
    assert_figures(out, [f"pid_{n}" for n in SEVEN_FIGURES] + ["ki_sweep"])


def test_block_diagram_rebuilds_law_3_and_draws_itself(runs):
    text, out = runs["block_diagram"]
    check, = numbers(r"law 3 rebuilt by hand: max \|e - e of tc.simulate\('pd-gravity'\)\| = "
                     r"NUMBERS rad", text)
    assert check < 1e-12
    own = numbers(r"PD \+ gravity \(no M\(q\)\): +NUMBERS rad", text)
    law3 = numbers(r"law 3, M\(q\)\(Kv de \+ Kp e\) \+ G: NUMBERS rad", text)
    assert np.all(own > law3)
    assert "controller --tau--> arm" in text and "arm --q--> tracking_error (-)" in text
    dot = (out / "my_closed_loop.dot").read_text()
    assert dot.startswith('digraph "my_closed_loop"')
    assert_figures(out, ["my_law"])


def test_a_bad_option_is_one_line_and_exit_2(tmp_path):
    done = subprocess.run([sys.executable, str(EXAMPLES / "computed_torque.py"),
                           "--tf", "-1", "--out", str(tmp_path)],
                          capture_output=True, text=True, env=dict(os.environ, MPLBACKEND="Agg"))
    assert done.returncode == 2
    assert "--tf must be > 0" in done.stderr and "Traceback" not in done.stderr
