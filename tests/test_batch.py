"""Batched simulation: every member against its own run and an independent flat model."""

import math

import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl.batch import (can_batch, integrate_batch, member_tolerances, simulate_batch,
                               sweep_batch)
from twolink_ctl.sweeps import run_point

from reference import reference_run

#: Every member must stay this close to its own tc.simulate at every sample [rad].
TOLERANCE = 1e-8

SHORT = tc.Scenario().replace(tf=2.0, samples=201)

#: A grid no other test uses: the real arm, the controller's arm and the gains.
POINTS = [{"m2": 0.83, "a1": 1.07, "kp": 130.0, "model_m2": 0.9},
          {"m2": 1.21, "a1": 0.94, "kp": 85.0, "model_m2": 1.3},
          {"m2": 1.02, "a1": 1.16, "kp": 160.0, "model_m2": 1.02}]


def _individual(law, point, scenario=SHORT):
    return tc.simulate(law, scenario, **point)


#: Example 3.4-1's laws and pd; laws with states and parameters of their own below.
CLASSIC = ("ct", "ct-gravity", "pd-gravity", "pid", "pd")


@pytest.mark.parametrize("law", CLASSIC)
def test_every_member_is_its_own_run(law):
    batch = integrate_batch(law, POINTS, SHORT)
    assert list(batch.status) == ["ok"] * len(POINTS)
    for i, point in enumerate(POINTS):
        alone = _individual(law, point)
        assert np.max(np.abs(batch.q[i] - alone.q)) < TOLERANCE
        assert np.max(np.abs(batch.e[i] - alone.e)) < TOLERANCE
        # The torque is the controller's output, evaluated after the run.
        assert np.max(np.abs(batch.tau[i] - alone.tau)) < 1e-5 * np.max(np.abs(alone.tau))


def test_members_match_an_independent_flat_model():
    # The flat model of tests/reference.py: plant and model given as (m1, m2, a1, a2, g).
    points = [{"m1": 1.3, "m2": 0.7, "ki": 200.0}, {"m1": 0.8, "m2": 1.4, "ki": 700.0}]
    scenario = SHORT.replace(model=tc.ArmParams())   # the controller believes Lewis's arm
    batch = integrate_batch("pid", points, scenario)
    for i, point in enumerate(points):
        flat = reference_run("pid", batch.t, ki=point["ki"],
                             plant=(point["m1"], point["m2"], 1.0, 1.0, 9.8),
                             model=(1.0, 1.0, 1.0, 1.0, 9.8))
        assert np.max(np.abs(batch.q[i] - flat["q"])) < TOLERANCE
        assert np.max(np.abs(batch.eps[i] - flat["eps"])) < TOLERANCE


def test_rows_are_the_sweeps_rows():
    law = tc.get_law("ct")
    result = simulate_batch(law, POINTS, SHORT)
    assert isinstance(result, tc.SweepResult) and len(result) == len(POINTS)
    for row, point in zip(result.rows, POINTS):
        alone = run_point(law, SHORT, point)
        assert list(row) == list(alone)
        for name in ("max_error", "max_error_last_half", "rms_error", "final_error"):
            assert row[name] == pytest.approx(alone[name], rel=1e-6, abs=1e-9)
        for name in ("peak_torque1", "peak_torque2"):
            assert row[name] == pytest.approx(alone[name], rel=1e-6)
        assert (row["status"], row["reason"], row["diverged"]) == ("ok", "", False)
        assert math.isnan(row["diverged_at"]) and row["nfev"] > 0


def test_a_law_written_on_two_vectors_runs_member_by_member():
    # A matrix product on 2-vectors does not take rows of members: the batch
    # finds out on its first call and calls the law member by member.
    def half_coriolis(signals, model, gains):
        q, dq = signals["q"], signals["dq"]
        a = signals["ddq_d"] + gains.kv * signals["de"] + gains.kp * signals["e"]
        return (tc.mass_matrix(q, model) @ a + 0.5 * tc.coriolis_vector(q, dq, model)
                + tc.gravity_torque(q, model))

    law = tc.Law("half-coriolis-batch", half_coriolis, reads=("q", "dq", "ddq_d", "e", "de"))
    short = SHORT.replace(tf=1.0, samples=101)
    points = POINTS[:2]       # two members: a matrix product (2, 2, 2) @ (2, 2) runs, wrongly
    batch = integrate_batch(law, points, short)
    assert batch.per_member_law
    for i, point in enumerate(points):
        assert np.max(np.abs(batch.q[i] - _individual(law, point, short).q)) < TOLERANCE
    # Its rows come from one run per member, a sweep's own.
    rows = simulate_batch(law, points, short).rows
    assert rows == [{**run_point(law, short, point), "wall_time": row["wall_time"]}
                    for point, row in zip(points, rows)]


@pytest.mark.skipif(not hasattr(tc, "Param") or "states" not in tc.Law.__dataclass_fields__,
                    reason="laws with parameters and states of their own are not in this version")
def test_a_law_with_parameters_and_states_of_its_own():
    def initial(signals, model, gains):
        return {"z": signals["q"]}

    def derivative(signals, state, model, gains):
        return {"z": (signals["q"] - state["z"]) / gains.T_f}

    def torque(signals, model, gains, state):
        w = (signals["q"] - state["z"]) / gains.T_f
        a = gains.kp * signals["e"] + gains.kv * (signals["dq_d"] - w)
        q1, q2 = signals["q"]
        m11, m12, m22 = tc.dynamics.mass_matrix_entries(q2, model)
        g1, g2 = tc.dynamics.gravity_torque_entries(q1, q2, model)
        return np.array([m11 * a[0] + m12 * a[1] + g1, m12 * a[0] + m22 * a[1] + g2])

    law = tc.Law("pd-filtered-batch", torque, reads=("q", "e", "dq_d"),
                 params={"T_f": tc.Param(0.01, unit="s", low=1e-5, high=1.0)},
                 states={"z": 2}, initial=initial, derivative=derivative)
    points = [{"T_f": 0.01, "m2": 0.9}, {"T_f": 0.004, "m2": 1.2}, {"T_f": 0.02, "m2": 1.0}]
    short = SHORT.replace(tf=1.0, samples=101)
    batch = integrate_batch(law, points, short)
    assert not batch.per_member_law
    for i, point in enumerate(points):
        alone = tc.simulate(law, short, **point)
        assert np.max(np.abs(batch.q[i] - alone.q)) < TOLERANCE


def test_a_third_that_diverges_leaves_the_others_unchanged():
    # Ki beyond Kp Kv = 2000 loses the reference (Lewis's PID): 2 of 6 diverge.
    stable = [{"ki": 300.0}, {"ki": 500.0}, {"ki": 800.0}, {"ki": 100.0}]
    unstable = [{"ki": 6000.0}, {"ki": 9000.0}]
    scenario = SHORT.replace(tf=3.0, samples=301, rtol=1e-9, atol=1e-9)
    mixed = simulate_batch("pid", stable[:2] + unstable[:1] + stable[2:] + unstable[1:],
                           scenario)
    alone = simulate_batch("pid", stable, scenario)
    rows = {row["ki"]: row for row in mixed.rows}
    for row in alone.rows:
        for name in ("max_error", "rms_error", "final_error", "peak_torque1"):
            assert rows[row["ki"]][name] == pytest.approx(row[name], rel=1e-7, abs=1e-10)
        assert rows[row["ki"]]["status"] == "ok"
    law = tc.get_law("pid")
    for point in unstable:
        mine, theirs = rows[point["ki"]], run_point(law, scenario, point)
        assert mine["status"] == theirs["status"] == "diverged"
        assert mine["reason"] == theirs["reason"]
        assert mine["diverged_at"] == pytest.approx(theirs["diverged_at"], rel=1e-6)
        assert mine["max_error"] == pytest.approx(theirs["max_error"], rel=1e-6)
    # A diverged member's samples end where its own run's do.
    batch = integrate_batch("pid", stable[:1] + unstable, scenario)
    for i, point in enumerate(unstable, start=1):
        run = tc.simulate("pid", scenario, **point)
        assert batch.kept[i] == len(run.t)
        assert np.max(np.abs(batch.member(i)["q"] - run.q)) < 1e-6


def test_a_member_whose_error_grows_is_unstable_as_its_own_run():
    if not hasattr(tc.simulation, "UNSTABLE_GROWTH"):
        pytest.skip("runs are not classified 'unstable' in this version")
    points, law = [{"ki": 1900.0}, {"ki": 2200.0}], tc.get_law("pid")
    rows = simulate_batch(law, points, tc.Scenario(), rtol=1e-9, atol=1e-9).rows
    for row, point in zip(rows, points):
        alone = run_point(law, tc.Scenario(), point)
        assert (row["status"], row["reason"]) == (alone["status"], alone["reason"])
    assert [row["status"] for row in rows] == ["ok", "unstable"]


def test_a_member_that_uses_up_its_budget_stops_alone():
    points = [{"max_steps": 2_000_000.0}, {"max_steps": 500.0}, {"max_steps": 2_000_000.0}]
    batch = integrate_batch("ct", points, SHORT)
    assert list(batch.status) == ["ok", "stopped", "ok"]
    assert "budget of 500" in batch.reason[1] and 0 < batch.stop_time[1] < SHORT.tf
    assert 500 <= batch.nfev[1] < batch.nfev[0]
    for i in (0, 2):
        assert np.max(np.abs(batch.q[i] - _individual("ct", {}).q)) < TOLERANCE


def test_tolerances_are_the_members_not_the_stacks():
    # One fast member among slow ones.  Over the stack, SciPy's RMS norm
    # spreads the fast member's error over all of them, so that its own
    # error is some sqrt(N) times what its tolerance allows; member by
    # member, it makes the error it makes alone.
    hard, easy = {"kp": 4000.0, "kv": 120.0, "ki": 0.0}, {"kp": 1.0, "kv": 2.0, "ki": 0.0}
    exact = tc.simulate("pid", SHORT, **hard).q          # LSODA at 1e-11
    loose = {"method": "DOP853", "rtol": 1e-7, "atol": 1e-7}

    def error(points, **options):
        return np.max(np.abs(integrate_batch("pid", points, SHORT, **loose, **options).q[0]
                             - exact))

    alone = error([hard])
    assert error([hard] + [easy] * 63) < 1.5 * alone
    assert error([hard] + [easy] * 63, per_member_norm=False) > 3 * alone
    # The implicit methods get 1/sqrt(N) of the member's tolerances instead.
    assert member_tolerances("Radau", 1e-8, 1e-8, 64) == (1.25e-9, 1.25e-9)


def test_an_implicit_method_with_a_block_diagonal_jacobian():
    batch = integrate_batch("pd", POINTS, SHORT.replace(tf=1.0, samples=101),
                            method="Radau", rtol=1e-9, atol=1e-9)
    for i, point in enumerate(POINTS):
        alone = _individual("pd", point, SHORT.replace(tf=1.0, samples=101))
        assert np.max(np.abs(batch.q[i] - alone.q)) < TOLERANCE
    sparsity = batch.response  # the run went through python-control
    assert sparsity.x.shape == (4 * len(POINTS), 101)


def test_chunks_give_the_rows_of_one_batch():
    points = [{"m2": 0.8 + 0.1 * k} for k in range(5)]
    loose = SHORT.replace(rtol=1e-9, atol=1e-9)
    whole = simulate_batch("pd-gravity", points, loose)
    seen = []
    chunked = simulate_batch("pd-gravity", points, loose, chunk=2,
                             progress=lambda done, total: seen.append((done, total)))
    for a, b in zip(whole.rows, chunked.rows):
        assert a["max_error"] == pytest.approx(b["max_error"], rel=1e-7)
        assert a["rms_error"] == pytest.approx(b["rms_error"], rel=1e-6)
    assert seen == [(2, 5), (4, 5), (5, 5)]


def test_which_sweeps_gain_from_a_batch():
    def on_vectors(signals, model, gains):
        return tc.mass_matrix(signals["q"], model) @ (gains.kp * signals["e"]) + \
            tc.gravity_torque(signals["q"], model)

    law = tc.Law("on-vectors-batch", on_vectors, reads=("q", "e"))
    assert can_batch("pid", ("ki", "m2"), count=64)
    assert not can_batch("pid", ("ki",), count=5)          # one run each is faster
    assert not can_batch("pid", ("tf",), count=64)         # the time grid is shared
    assert not can_batch(law, ("m2",), count=64)           # a matrix product on 2-vectors


def test_a_grid_runs_as_a_sweep_does():
    result = sweep_batch("pid", {"kp": [90.0, 110.0], "ki": [0.0, 400.0]},
                         SHORT.replace(tf=0.5, samples=51))
    assert result.parameters == ("kp", "ki") and result.grid["ki"] == (0.0, 400.0)
    assert result.column("kp").tolist() == [90.0, 90.0, 110.0, 110.0]


@pytest.mark.parametrize("points, words", [
    ([], "at least one member"),
    ({"m2": [1.0, 1.1]}, "list of points"),
    ([{"m2": 1.0}, {"m1": 1.0}], "same parameters"),
    ([{"tf": 3.0}], "changes the diagram or the time grid"),
    ([{"tau_max": 3.0}], "changes the diagram or the time grid"),
    ([{"law": "ct"}], "share one law"),
    ([{"mm2": 1.0}], "did you mean"),
    ([{"m2": -1.0}], "m2"),
    ([{"kp": 0.0}], "kp"),
])
def test_bad_input_is_one_line(points, words):
    with pytest.raises(tc.ParameterError) as info:
        simulate_batch("pid", points, SHORT)
    message = str(info.value)
    assert words in message and "\n" not in message


def test_a_block_without_batched_evaluation_is_one_line():
    import control as ct

    if "blocks" not in tc.Law.__dataclass_fields__:
        pytest.skip("laws that bring blocks are not in this version")
    def torque(signals, model, gains):
        return tc.LAWS["pd"].torque({"q": signals["qf"], "e": signals["e"],
                                     "de": signals["de"]}, model, gains)

    odd = ct.nlsys(lambda t, x, u, params: 100.0 * (np.asarray(u) - np.asarray(x)), None,
                   inputs=["q[0]", "q[1]"], outputs=["qf[0]", "qf[1]"],
                   states=["qf[0]", "qf[1]"], name="smoother")
    law = tc.Law("smoothed-pd-batch", torque, reads=("qf", "e", "de"),
                 blocks=lambda scenario: [odd])
    with pytest.raises(tc.ParameterError) as info:
        simulate_batch(law, [{"m2": 1.0}], SHORT)
    assert "smoother" in str(info.value) and "\n" not in str(info.value)


def test_a_dask_cluster_gives_the_serial_batch():
    distributed = pytest.importorskip("distributed")
    points = [{"m1": 0.9 + 0.05 * k, "kv": 18.0 + k} for k in range(4)]
    loose = SHORT.replace(tf=1.0, samples=101, rtol=1e-8, atol=1e-8)
    serial = simulate_batch("pid", points, loose, chunk=2)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster):
        spread = simulate_batch("pid", points, loose, chunk=2, n_jobs=-1, backend="dask")
    assert spread.backend == "batch+dask"
    for a, b in zip(serial.rows, spread.rows):
        assert {k: v for k, v in a.items() if k != "wall_time"} == \
            {k: v for k, v in b.items() if k != "wall_time"}



def test_the_performance_page_shows_the_committed_ensemble_benchmark():
    import json
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    sys.path.insert(0, str(root / "tests" / "benchmarks"))
    import performance_tables

    results = sorted((root / "tests" / "benchmarks" / "results" / "ensemble").glob("*.json"))
    assert results, "no ensemble benchmark committed"
    page = (root / "docs" / "performance.md").read_text()
    shown = page.split("<!-- ensemble -->\n")[1].split("<!-- /ensemble -->")[0]
    assert shown == performance_tables.ensemble_markdown(json.loads(results[-1].read_text()))
