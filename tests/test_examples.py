"""Every lesson in examples/ runs, headless, and prints what the theory says.

The scripts are started together, each in a process of its own forked from
the test's (:mod:`forked_scripts`: none imports the package again), and
each test reads one script's output; one test runs a lesson's law file
through the simulate command.  Horizons are shortened
with ``--tf`` where the lesson's numbers do not need the full 10 s.
"""

import os
import re
from pathlib import Path

import numpy as np
import pytest

import forked_scripts
import textbook_lessons
from conftest import run_command

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

#: Command-line options of each lesson in the test run.
OPTIONS = {
    "computed_torque": [],      # the whole 10 s: its second half shows the solver's floor
    "dropping_coriolis": ["--tf", "6"],
    "no_feedforward": ["--tf", "6"],
    "pid_and_stability": ["--tf", "8"],
    "my_law": ["--tf", "6"],
    "pd_without_inertia": ["--tf", "8"],
}
OPTIONS |= textbook_lessons.OPTIONS

SEVEN_FIGURES = ("angles", "velocities", "phase", "tool_desired", "tool_path",
                 "torques", "errors")

NUMBER = r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?"


def numbers(pattern, text):
    """The numbers captured by `pattern` (which has NUMBERS where they go)."""
    match = re.search(pattern.replace("NUMBERS", rf"((?:{NUMBER}%?(?:, )?)+)"), text)
    assert match, f"no line matches {pattern!r} in:\n{text}"
    return np.array([float(v.rstrip("%")) for v in match.group(1).split(", ")])


#: Lessons with a test file of their own, not run here: robustness
#: (tests/test_robustness.py checks it against single simulations).
CHECKED_ELSEWHERE = ("robustness",)


def lesson_names():
    return sorted(p.stem for p in EXAMPLES.glob("*.py")
                  if not p.name.startswith("_") and p.stem not in CHECKED_ELSEWHERE)


def test_every_lesson_is_checked():
    assert lesson_names() == sorted(OPTIONS)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Start every lesson at once; ``runs[name]`` waits for one and returns it."""
    if not hasattr(os, "fork"):
        pytest.skip("the lessons are started by fork")
    log = tmp_path_factory.mktemp("lesson-output")
    started = {}
    for name in lesson_names():
        out = tmp_path_factory.mktemp(name)
        pid = forked_scripts.start(EXAMPLES / f"{name}.py",
                                   ["--out", out, *OPTIONS.get(name, [])], out,
                                   log / f"{name}.out", log / f"{name}.err")
        started[name] = (pid, out)
    finished = {}

    class Runs:
        def __getitem__(self, name):
            if name not in finished:
                pid, out = started[name]
                status = forked_scripts.exit_status(pid, timeout=240)
                stderr = (log / f"{name}.err").read_text()
                assert status == 0, f"{name} failed:\n{stderr}"
                assert "Traceback" not in stderr, stderr
                finished[name] = ((log / f"{name}.out").read_text(), out)
            return finished[name]

    yield Runs()
    for name, (pid, _) in started.items():
        if name not in finished:          # not asked for (-k): stop it
            forked_scripts.stop(pid)
            forked_scripts.exit_status(pid, timeout=60)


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
    original, = numbers(r"original's ode23 settings: max \|e - closed form\| = NUMBERS rad",
                        text)
    assert 1e-6 < original < 1e-3
    # What the simulation shows late in the run is the solver's floor: the
    # closed form itself is far below it, and a tighter tolerance lowers it.
    floor, = numbers(r"the simulated error reaches NUMBERS rad", text)
    tight, = numbers(r"with rtol = atol = 1e-12 the floor drops to NUMBERS rad", text)
    assert tight < floor / 10 and floor < 1e-10
    e0, de0, rate = np.array([-0.1, 0.1]), np.array([0.1 * np.pi, 0.0]), 10.0
    final, = numbers(r"the closed form at t = 10 s: NUMBERS rad", text)
    np.testing.assert_allclose(final, np.abs((e0 + (de0 + rate * e0) * 10) * np.exp(-100)).max(),
                               rtol=0.05)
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


def flat_loop(torque, t_eval, x0=(0.1, 0.0, 0.0, 0.0), amplitude=0.1, tf=None):
    """An independent closed loop: Lewis's arm written out here, the law `torque`."""
    from scipy.integrate import solve_ivp

    m1 = m2 = a1 = a2 = 1.0
    g, w = 9.8, np.pi

    def arm_terms(q, dq):
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        m = np.array([[(m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * c2,
                       m2 * a2**2 + m2 * a1 * a2 * c2],
                      [m2 * a2**2 + m2 * a1 * a2 * c2, m2 * a2**2]])
        v = np.array([-m2 * a1 * a2 * (2 * dq[0] * dq[1] + dq[1]**2) * s2,
                      m2 * a1 * a2 * dq[0]**2 * s2])
        grav = np.array([(m1 + m2) * g * a1 * np.cos(q[0]) + m2 * g * a2 * np.cos(q[0] + q[1]),
                         m2 * g * a2 * np.cos(q[0] + q[1])])
        return m, v, grav

    def reference(t):
        q_d = amplitude * np.array([np.sin(w * t), np.cos(w * t)])
        dq_d = amplitude * w * np.array([np.cos(w * t), -np.sin(w * t)])
        return q_d, dq_d, -w**2 * q_d

    def f(t, x):
        q, dq = x[:2], x[2:]
        m, v, grav = arm_terms(q, dq)
        tau = torque(q, dq, *reference(t), arm_terms)
        return np.concatenate([dq, np.linalg.solve(m, tau - v - grav)])

    done = solve_ivp(f, (0.0, t_eval[-1]), x0, method="DOP853", t_eval=t_eval,
                     rtol=1e-10, atol=1e-10)
    q_d = np.array([reference(t)[0] for t in t_eval]).T
    return q_d - done.y[:2]


def steady_amplitude(e, t, since):
    window = t >= since
    return (e[:, window].max(axis=1) - e[:, window].min(axis=1)) / 2


def test_my_law_runs_from_its_file_and_matches_its_equations(runs):
    text, out = runs["my_law"]
    assert "registered law pd-feedforward" in text
    check, = numbers(r"max \|q - q_plain\| = NUMBERS rad", text)
    assert check < 1e-9
    kp, kv = 100.0, 20.0

    def pd_feedforward(q, dq, q_d, dq_d, ddq_d, arm_terms):
        m, v, grav = arm_terms(q_d, dq_d)
        return m @ ddq_d + v + grav + kp * (q_d - q) + kv * (dq_d - dq)

    def pd(q, dq, q_d, dq_d, ddq_d, arm_terms):
        return arm_terms(q, dq)[2] + kp * (q_d - q) + kv * (dq_d - dq)

    t = np.linspace(0.0, 6.0, 1000)
    for name, torque in (("pd-feedforward", pd_feedforward), ("pd", pd)):
        printed = numbers(rf"over the last half, {name} *\n +NUMBERS rad", text)
        independent = np.abs(flat_loop(torque, t)[:, t >= 3.0]).max(axis=1)
        np.testing.assert_allclose(printed, independent, rtol=2e-3)
    assert_figures(out, ["my_law", "pd-feedforward_errors", "filtered_states"])
    # A law with a memory: its own integral is pid's, and a filtered rate
    # costs more error the slower the filter.
    own, = numbers(r"against the built-in pid max \|q - q_pid\| = NUMBERS rad", text)
    assert own < 1e-9
    slow, middle, fast = (numbers(rf"T_f = {T_f} +s: max \|e\| over the last half NUMBERS rad",
                                  text)[0] for T_f in ("0.02", "0.005", "0.001"))
    assert slow > middle > fast > 1e-6


def test_textbook_lessons(runs):
    for name, check in textbook_lessons.CHECKS.items():
        text, out = runs[name]
        check(text)
        assert_figures(out, textbook_lessons.FIGURES[name])


def test_my_law_file_runs_through_the_simulate_command(tmp_path):
    status, _, stderr = run_command("simulate", "--law",
                                    f"{EXAMPLES / 'my_law.py'}:pd_feedforward", "--no-plots",
                                    "--tf", "2", "--out", tmp_path)
    assert status == 0, stderr
    assert (tmp_path / "pd-feedforward.csv").is_file()


def test_pd_lesson_matches_an_independent_computation(runs):
    text, out = runs["pd_without_inertia"]
    kp, kv = 100.0, 20.0
    # Regulation: W = 1/2 dq'M dq + 1/2 Kp |e|^2 never grows (dW/dt = -Kv |dq|^2).
    rise, = numbers(r"largest change of W between samples: NUMBERS J", text)
    assert rise <= 1e-9
    balance, = numbers(r"relative mismatch NUMBERS", text)
    assert balance < 1e-2
    # At rest at q = 0: M = [[5, 2], [2, 1]] for Lewis's arm, so
    # det(M s^2 + Kv s + Kp I) = (5s^2 + 20s + 100)(s^2 + 20s + 100) - 4 s^4.
    quartic = np.polymul([5, kv, kp], [1, kv, kp]) - np.array([4, 0, 0, 0, 0])
    roots = np.roots(quartic)
    printed = re.search(r"poles of the linearised diagram: +(.*) 1/s", text).group(1)
    values = []
    for part in printed.split(", "):
        real, _, imag = part.partition(" +/- ")
        values.append(complex(float(real), float(imag.rstrip("j")) if imag else 0.0))
    expected = sorted({(round(r.real, 4), round(abs(r.imag), 4)) for r in roots})
    np.testing.assert_allclose(sorted((v.real, v.imag) for v in values), expected, atol=2e-4)
    # Tracking: the simulated steady error against an independent flat
    # integration of tau = Kp e + Kv de + G(q).
    def pd(q, dq, q_d, dq_d, ddq_d, arm_terms):
        return arm_terms(q, dq)[2] + kp * (q_d - q) + kv * (dq_d - dq)

    t = np.linspace(0.0, 8.0, 1000)
    since = float(re.search(rf"whole cycles from t = ({NUMBER}) s", text).group(1))
    simulated = numbers(r"pd, simulated: +NUMBERS rad", text)
    np.testing.assert_allclose(simulated, steady_amplitude(flat_loop(pd, t), t, since),
                               rtol=2e-3)
    # The linear prediction |H(jw) Q|, H = (M s^2 + Kv s + Kp)^-1 M s^2 at q = 0.
    m, s = np.array([[5.0, 2.0], [2.0, 1.0]]), 1j * np.pi
    h = np.linalg.solve(m * s**2 + kv * s * np.eye(2) + kp * np.eye(2), m * s**2)
    predicted = numbers(r"pd, predicted \(linearised at q = 0\): +NUMBERS rad", text)
    np.testing.assert_allclose(predicted, np.abs(h @ np.array([-0.1j, 0.1])), rtol=1e-3)
    assert np.all(np.abs(simulated - predicted) / predicted < 0.02)
    assert_figures(out, ["pd_lesson", "pd_errors"])


def test_a_bad_option_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "out"
    pid = forked_scripts.start(EXAMPLES / "computed_torque.py", ["--tf", "-1", "--out", out],
                               tmp_path, tmp_path / "stdout", tmp_path / "stderr")
    status, stderr = forked_scripts.exit_status(pid, timeout=60), (tmp_path / "stderr").read_text()
    assert status == 2
    assert "--tf must be > 0" in stderr and "Traceback" not in stderr
