"""The robustness lesson (examples/robustness.py) against independent computations.

Its rows (payload study and Monte Carlo, members of batches) must be what
single ``tc.simulate`` runs of the same arms give, within the batch's
accuracy; its draws must be reproducible
from the random seed and lie within +/-20 % of Example 3.4-1's arm; its
statistics must be those of its own rows; and a Monte Carlo on a local
Dask cluster must give the rows of the serial one.
"""

import csv
import functools
import importlib.util
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import twolink_ctl as tc

import forked_scripts

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPT = EXAMPLES / "robustness.py"

#: The short runs of these tests [s]: each row must equal a single run of
#: the same length, which needs no steady state.
TF = 2.0
TAU_MAX = (60.0, 25.0)


@functools.cache
def lesson():
    """The lesson's module, imported from its file (examples/ is no package)."""
    if str(EXAMPLES) not in sys.path:
        sys.path.insert(0, str(EXAMPLES))
    spec = importlib.util.spec_from_file_location("robustness_lesson", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def scenario(tf=TF):
    """The study's scenario written out here: nominal model, rtol = atol = 1e-8, 50 samples/s."""
    return tc.Scenario(model=tc.ArmParams(), tf=tf, samples=int(50 * tf) + 1,
                       rtol=1e-8, atol=1e-8)


def accurate(tf=TF):
    """The study's scenario at the default tolerances: what its rows must be close to."""
    return scenario(tf).replace(rtol=tc.Scenario().rtol, atol=tc.Scenario().atol)


#: A batch member's metrics against its own accurate run [rad]: each member
#: is within 1e-8 rad of the exact solution (DOP853 at the study's 1e-8 per
#: member, 1e-9 under the torque limit, its error norm member by member),
#: the accurate run far closer.
ROW_TOLERANCE = 1e-8


def read_csv(path):
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """``robustness.py --quick --draws 4 --tf 2 --jobs 1``, as a reader runs it."""
    out = tmp_path_factory.mktemp("robustness")
    log = tmp_path_factory.mktemp("robustness-output")
    pid = forked_scripts.start(SCRIPT, ["--quick", "--draws", "4", "--random-seed", "11",
                                        "--tf", TF, "--jobs", "1", "--out", out],
                               out, log / "out", log / "err")
    status, stderr = forked_scripts.exit_status(pid, timeout=120), (log / "err").read_text()
    assert status == 0, stderr
    assert "Traceback" not in stderr, stderr
    return (log / "out").read_text(), out


def test_quick_run_writes_its_files(quick_run):
    text, out = quick_run
    for name in ("payload.png", "monte_carlo.png"):
        assert (out / name).stat().st_size > 10_000, name
    payload, monte_carlo = read_csv(out / "payload.csv"), read_csv(out / "monte_carlo.csv")
    # Five payloads for each law and variant: 2 variants, and 4 for pid.
    variants = {(r["law"], r["tau_max1"], r["anti_windup"]) for r in payload}
    laws = lesson().LAWS
    assert len(variants) == 2 * len(laws) + 2 and len(payload) == 5 * len(variants)
    assert len(monte_carlo) == 4 * len(laws)
    assert not list(out.glob(".*.part"))
    assert f"files written to {out}/:" in text


def payload_row(rows, law, payload, tau_max=None, anti_windup="none"):
    limit = "nan" if tau_max is None else repr(float(tau_max[0]))
    found = [r for r in rows if r["law"] == law and float(r["payload"]) == payload
             and r["tau_max1"] == limit and r["anti_windup"] == anti_windup]
    assert len(found) == 1, (law, payload, tau_max, anti_windup)
    return found[0]


@pytest.mark.parametrize("law, payload, tau_max, anti_windup", [
    ("ct", 0.0, None, "none"), ("ct", 2.0, None, "none"), ("pid", 0.0, None, "none"),
    ("pid", 2.0, None, "none"), ("pid", 2.0, TAU_MAX, "none"),
    ("pid", 2.0, TAU_MAX, "backcalc"), ("pd", 2.0, TAU_MAX, "none")])
def test_payload_rows_are_single_simulations(quick_run, law, payload, tau_max,
                                            anti_windup):
    _, out = quick_run
    row = payload_row(read_csv(out / "payload.csv"), law, payload, tau_max, anti_windup)
    changes = {} if tau_max is None else {"tau_max": tau_max}
    if anti_windup != "none":
        changes["anti_windup"] = anti_windup
    # The payload is on the real arm only: the controller believes the nominal arm.
    alone = tc.simulate(law, accurate().replace(payload=payload, **changes))
    assert alone.scenario.controller_model.payload == 0.0
    metrics = alone.metrics()
    for name in ("max_error_last_half", "max_error", "rms_error"):
        assert float(row[name]) == pytest.approx(metrics[name], rel=0, abs=ROW_TOLERANCE), name
    assert row["diverged"] == str(alone.diverged)
    if tau_max is not None:
        assert float(row["peak_torque1"]) <= tau_max[0] + 1e-9
        assert float(row["peak_torque2"]) <= tau_max[1] + 1e-9


def test_recorded_numbers_are_those_of_single_simulations(quick_run):
    """What the docs page quotes (numbers.json) is what tc.simulate gives, as printed."""
    _, out = quick_run
    numbers = {k: v["text"] for k, v in json.loads((out / "numbers.json").read_text()).items()}
    for key, law, payload, changes in (
            ("ct_free_0", "ct", 0.0, {}), ("ct_free_max", "ct", 2.0, {}),
            ("pid_free_mid", "pid", 1.0, {}),
            ("pid_backcalc_max", "pid", 2.0, {"tau_max": TAU_MAX, "anti_windup": "backcalc"}),
            ("pd_limit_max", "pd", 2.0, {"tau_max": TAU_MAX})):
        alone = tc.simulate(law, accurate().replace(payload=payload, **changes))
        printed, value = float(numbers[key]), alone.metrics()["max_error_last_half"]
        # Printed to three figures: equal as printed, or within the batch's accuracy.
        assert numbers[key] == f"{value:.2e}" or abs(printed - value) <= \
            0.5e-2 * 10 ** math.floor(math.log10(value)) + ROW_TOLERANCE, key
    assert (numbers["tau_max1"], numbers["tau_max2"], numbers["draws"]) == ("60", "25", "4")
    assert numbers["random_seed"] == "11" and numbers["payload_max"] == "2"


def test_anti_windup_keeps_the_arm_where_windup_loses_it():
    """Under the limit (60, 25) N m with 2 kg at the tool, pid winds up and is lost.

    Measured (7 s runs; 10 s give the same figures to three digits): without
    anti-windup pid diverges at t = 5.60 s (second-half error 3.35 rad when
    it is stopped); with clamp it ends with 1.02 rad, with back-calculation
    1.00 rad (the motors cannot give what the reference needs from 1.07 kg
    on).  At 0.5 kg the limit is never reached and all four runs are the
    same, 1.49e-2 rad.
    """
    module = lesson()
    curves = module.payload_study(scenario(tf=7.0), (0.5, 2.0), TAU_MAX, laws=("pid",),
                                  n_jobs=1)
    by_label = {c["label"]: c["sweep"] for c in curves}
    assert list(by_label) == ["no limit", "limit", "limit + clamp", "limit + backcalc"]
    error = {label: r.column("max_error_last_half") for label, r in by_label.items()}
    diverged = {label: r.column("diverged") for label, r in by_label.items()}
    assert diverged["limit"].tolist() == [False, True]
    assert 5.0 < by_label["limit"].column("diverged_at")[1] < 6.5
    for mode in ("clamp", "backcalc"):
        assert not diverged[f"limit + {mode}"].any()
        assert 0.8 < error[f"limit + {mode}"][1] < 1.2
    assert not diverged["no limit"].any() and error["no limit"][1] < 0.07
    # Four batches of different diagrams take their own steps: equal within
    # their accuracy.
    at_half = [e[0] for e in error.values()]
    assert max(at_half) - min(at_half) < 1e-9 and 0.014 < at_half[0] < 0.016


def test_unknown_payload_error_grows_as_its_gravity_over_kp(quick_run):
    """Computed torque's steady error ~ M0^-1 (G - G0) / Kp, with G - G0 = m_p g (2, 1) at q = 0.

    At q = 0, M0 = [[5, 2], [2, 1]] and M0^-1 m_p g (2, 1) = m_p g (0, 1):
    joint 2 sees m_p g / Kp = 0.196 rad at 2 kg; the simulated error is
    0.205 rad (the reference's motion adds the rest), already in the
    second second of a 2 s run (the loop's poles are at -10 1/s).
    """
    _, out = quick_run
    rows = read_csv(out / "payload.csv")
    error = float(payload_row(rows, "ct", 2.0)["max_error_last_half"])
    estimate = 2.0 * 9.8 / 100.0
    assert abs(error - estimate) / estimate < 0.1


def test_monte_carlo_draws_come_from_the_random_seed(quick_run):
    _, out = quick_run
    rows = [r for r in read_csv(out / "monte_carlo.csv") if r["law"] == "pid"]
    drawn = np.array([[float(r[name]) for name in ("m1", "m2", "a1", "a2")] for r in rows])
    # Example 3.4-1's arm is 1 kg, 1 kg, 1 m, 1 m: the draws are the factors.
    expected = np.random.default_rng(11).uniform(0.8, 1.2, size=(4, 4))
    np.testing.assert_array_equal(drawn, expected)


def test_draws_are_reproducible_within_twenty_percent_and_change_with_the_seed():
    module = lesson()
    first, again = module.monte_carlo_points(200, 5), module.monte_carlo_points(200, 5)
    assert first == again
    values = np.array([[p[k] for k in ("m1", "m2", "a1", "a2")] for p in first])
    assert values.min() >= 0.8 and values.max() <= 1.2
    # Uniform over the whole band, not a corner of it.
    assert values.min() < 0.81 and values.max() > 1.19
    assert abs(values.mean() - 1.0) < 0.02
    other = np.array([[p[k] for k in ("m1", "m2", "a1", "a2")]
                      for p in module.monte_carlo_points(200, 6)])
    assert not np.any(np.isclose(values, other, rtol=0, atol=1e-12).all(axis=1))
    heavier = module.monte_carlo_points(3, 5, nominal=tc.ArmParams(m1=2.0, a2=0.5))
    assert all(1.6 <= p["m1"] <= 2.4 and 0.4 <= p["a2"] <= 0.6 for p in heavier)


@pytest.mark.parametrize("law", ["ct", "pd"])
def test_monte_carlo_rows_are_single_simulations_on_the_drawn_arms(quick_run, law):
    _, out = quick_run
    rows = [r for r in read_csv(out / "monte_carlo.csv") if r["law"] == law]
    for row in rows[:2]:
        arm = tc.ArmParams(**{k: float(row[k]) for k in ("m1", "m2", "a1", "a2")})
        alone = tc.simulate(law, accurate().replace(arm=arm))
        assert alone.scenario.controller_model == tc.ArmParams()
        assert float(row["max_error_last_half"]) == pytest.approx(
            alone.metrics()["max_error_last_half"], rel=0, abs=ROW_TOLERANCE)


def order_statistic(values, fraction):
    """The smallest value that at least `fraction` of `values` do not exceed."""
    ordered = np.sort(values)
    return ordered[math.ceil(fraction * len(ordered)) - 1]


def test_printed_table_is_the_spread_of_the_rows(quick_run):
    text, out = quick_run
    rows = read_csv(out / "monte_carlo.csv")
    number = r"([-+]?\d\.\d+e[-+]\d+|diverged)"
    for law in lesson().LAWS:
        line = re.search(rf"^ +{re.escape(law)} +{number} +{number} +{number} +(\d+) of 4$",
                         text, re.MULTILINE)
        assert line, f"no table line for {law} in:\n{text}"
        mine = [r for r in rows if r["law"] == law]
        errors = np.array([math.inf if r["diverged"] == "True"
                           else float(r["max_error_last_half"]) for r in mine])
        for printed, value in zip(line.groups()[:3], (order_statistic(errors, 0.5),
                                                      order_statistic(errors, 0.9),
                                                      errors.max())):
            assert float(printed) == pytest.approx(value, rel=5e-3)
        assert int(line.group(4)) == sum(r["diverged"] == "True" for r in mine)


def test_spread_statistics_count_a_diverged_draw_as_lost():
    stats = lesson().spread_statistics([0.3, 0.1, 0.2, 0.4, 9.0], [False] * 4 + [True])
    assert stats == {"median": 0.3, "p90": math.inf, "worst": math.inf, "diverged": 1,
                     "draws": 5}
    stats = lesson().spread_statistics(np.arange(1.0, 11.0), np.zeros(10, bool))
    assert (stats["median"], stats["p90"], stats["worst"]) == (5.0, 9.0, 10.0)


def flat_needed_torque(q, dq, ddq, payload):
    """M ddq + V + G of Lewis's arm (1 kg, 1 kg, 1 m, 1 m) with `payload` at the tool."""
    m1, m2, a1, a2, g = 1.0, 1.0 + payload, 1.0, 1.0, 9.8
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = (m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * c2
    m12 = m2 * a2**2 + m2 * a1 * a2 * c2
    m22 = m2 * a2**2
    v = (-m2 * a1 * a2 * (2 * dq[0] * dq[1] + dq[1]**2) * s2, m2 * a1 * a2 * dq[0]**2 * s2)
    grav = ((m1 + m2) * g * a1 * np.cos(q[0]) + m2 * g * a2 * np.cos(q[0] + q[1]),
            m2 * g * a2 * np.cos(q[0] + q[1]))
    return np.array([m11 * ddq[0] + m12 * ddq[1] + v[0] + grav[0],
                     m12 * ddq[0] + m22 * ddq[1] + v[1] + grav[1]])


def test_limit_payload_is_where_the_reference_needs_more_than_the_limit():
    found = lesson().limit_payload(scenario(), TAU_MAX)
    w, t = np.pi, np.linspace(0.0, 2.0, 4001)
    q = 0.1 * np.array([np.sin(w * t), np.cos(w * t)])
    dq = 0.1 * w * np.array([np.cos(w * t), -np.sin(w * t)])
    limit = np.array(TAU_MAX)[:, None]
    assert np.all(np.abs(flat_needed_torque(q, dq, -w**2 * q, found - 1e-3)) < limit)
    assert np.any(np.abs(flat_needed_torque(q, dq, -w**2 * q, found + 1e-3)) > limit)
    assert 1.0 < found < 1.2


def test_a_run_that_winds_up_under_the_limit_needs_the_tighter_tolerance():
    """Among the payloads, the one that winds up at 2 kg: 1e-5 rad off at 1e-8."""
    from twolink_ctl.batch import integrate_batch

    module = lesson()
    limited = scenario().replace(tau_max=TAU_MAX)
    exact = tc.simulate("pid", limited.replace(method="DOP853", rtol=1e-12, atol=1e-12),
                        payload=2.0).q
    points = [{"payload": p} for p in (0.0, 0.5, 1.0, 1.5, 2.0)]
    loose = integrate_batch("pid", points, limited).q[-1]
    tight = integrate_batch("pid", points, limited.replace(
        rtol=module.LIMITED_TOLERANCE, atol=module.LIMITED_TOLERANCE)).q[-1]
    assert np.max(np.abs(loose - exact)) > 1e-6
    assert np.max(np.abs(tight - exact)) < ROW_TOLERANCE


def test_the_progress_line_counts_the_runs():
    import io

    stream = io.StringIO()
    line = lesson().ProgressLine(stream)
    for done in (3, 50, 51, 100):
        line(done, 100)
    assert stream.getvalue().splitlines() == [
        "robustness: 3 of 100 runs", "robustness: 50 of 100 runs",
        "robustness: 100 of 100 runs"]


def test_a_bad_option_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "out"
    pid = forked_scripts.start(SCRIPT, ["--draws", "0", "--out", out], tmp_path,
                               tmp_path / "stdout", tmp_path / "stderr")
    status, stderr = forked_scripts.exit_status(pid, timeout=60), (tmp_path / "stderr").read_text()
    assert status == 2, stderr
    assert "Traceback" not in stderr
    assert stderr.splitlines()[-1].endswith("argument --draws: must be at least 1, got 0")
    assert not out.exists()


@pytest.mark.parametrize("check, text, message", [
    ("_positive_int", "many", "expected a whole number, got 'many'"),
    ("_positive_int", "-3", "must be at least 1, got -3"),
    ("_jobs", "0", "must not be 0"),
    ("_jobs", "2.5", "expected a whole number"),
    ("_seed", "-1", "must be 0 or more, got -1")])
def test_option_values_are_checked(check, text, message):
    import argparse

    with pytest.raises(argparse.ArgumentTypeError, match=re.escape(message)):
        getattr(lesson(), check)(text)


def test_monte_carlo_on_a_local_dask_cluster_gives_the_serial_rows():
    distributed = pytest.importorskip("distributed")
    module = lesson()
    short = scenario(tf=2.0)
    points, laws = module.monte_carlo_points(4, 2026), ("ct", "pid")
    serial = module.monte_carlo_study(short, points, laws, n_jobs=1)
    # Worker threads in this process: the lesson's batches, sent through
    # Dask's own scheduler; chunks of the same members give the same numbers.
    with distributed.LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        clustered = module.monte_carlo_study(short, points, laws, backend="dask")
        assert len(client.scheduler_info()["workers"]) == 2
    assert list(clustered) == list(serial) == list(laws)
    for law in serial:
        assert len(clustered[law]) == 4 and clustered[law].backend == "batch+dask"
        for mine, theirs in zip(serial[law].rows, clustered[law].rows):
            assert same_row(mine, theirs), (law, mine, theirs)


def same_row(mine, theirs):
    """Rows equal in every column but the worker's wall time (NaN equal to NaN)."""
    if set(mine) != set(theirs):
        return False
    for key in set(mine) - {"wall_time"}:
        a, b = mine[key], theirs[key]
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            continue
        if a != b:
            return False
    return True
