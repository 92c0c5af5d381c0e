"""Simulated runs against theory and an independent high-accuracy integration."""

import csv

import numpy as np
import pytest

import twolink_ctl as tc
from conftest import LAW_NAMES
from reference import reference_run

T = np.linspace(0, 10, 1000)


@pytest.fixture(scope="module")
def references():
    return {law: reference_run(law, T) for law in LAW_NAMES}


@pytest.mark.parametrize("law", LAW_NAMES)
def test_default_solver_matches_independent_reference(law, default_results, references):
    r, ref = default_results[law], references[law]
    np.testing.assert_array_equal(r.t, T)
    assert np.max(np.abs(r.q - ref["q"])) < 1e-9      # promised: 1e-6 rad
    assert np.max(np.abs(r.dq - ref["dq"])) < 1e-8
    assert np.max(np.abs(r.e - ref["e"])) < 1e-9
    assert np.max(np.abs(r.tau - ref["tau"])) < 1e-6  # promised: 1e-4 N m
    if law == "pid":
        assert np.max(np.abs(r.eps - ref["eps"])) < 1e-9
    else:
        assert r.eps is None
    if law == "adaptive":
        assert np.max(np.abs(r.states["theta_hat"] - ref["theta_hat"])) < 1e-8


def test_computed_torque_error_is_the_critically_damped_solution(default_results):
    """With the exact model, law ct gives e'' + Kv e' + Kp e = 0 (Kv=20, Kp=100)."""
    r = default_results["ct"]
    t = r.t
    e0 = np.array([0.0 - 0.1, 0.1 - 0.0])
    de0 = np.array([0.1 * np.pi, 0.0])
    exact = (e0[:, None] + (de0 + 10 * e0)[:, None] * t) * np.exp(-10 * t)
    np.testing.assert_allclose(r.e, exact, rtol=0, atol=1e-10)
    # The exact error is below 1e-21 rad after 5 s: what is left is the
    # default solver's floor, which it keeps within its promised 1e-9 rad.
    assert np.max(np.abs(r.e[:, t > 5])) < 1e-10


@pytest.mark.parametrize("kp,kv", [(25.0, 6.0), (400.0, 30.0)])
def test_computed_torque_error_obeys_the_linear_ode_for_other_gains(kp, kv):
    r = tc.simulate("ct", kp=kp, kv=kv, tf=3.0, samples=301)
    lam = np.roots([1, kv, kp])
    e0 = r.e[:, 0]
    de0 = r.de[:, 0]
    # e = c1 exp(l1 t) + c2 exp(l2 t), distinct roots
    c2 = (de0 - lam[0] * e0) / (lam[1] - lam[0])
    c1 = e0 - c2
    exact = np.real(c1[:, None] * np.exp(lam[0] * r.t) + c2[:, None] * np.exp(lam[1] * r.t))
    np.testing.assert_allclose(r.e, exact, atol=1e-9)


def test_model_mismatch_breaks_the_exact_cancellation():
    wrong = tc.ArmParams(m2=1.5)
    r = tc.simulate("ct", model=wrong, tf=4.0, samples=401)
    assert r.scenario.controller_model == wrong
    ref = reference_run("ct", r.t, model=(1.0, 1.5, 1.0, 1.0, 9.8))
    np.testing.assert_allclose(r.q, ref["q"], atol=1e-9)
    assert np.max(np.abs(r.e[:, r.t > 3])) > 1e-4  # no longer decays to zero


def test_matlab_ode23_settings_reproduce_the_original_within_its_accuracy(references):
    for law in ("ct", "pid"):
        r = tc.simulate(law, **tc.MATLAB_ODE23)
        assert r.scenario.method == "RK23" and r.scenario.rtol == 1e-3
        err = np.max(np.abs(r.q - references[law]["q"]))
        # ode23's own error at RelTol 1e-3: visible, but well below the signal.
        assert 1e-6 < err < 1e-3


def test_laws_rank_as_the_lesson_says(default_results):
    """ct tracks exactly; dropping terms costs accuracy; the integral wins some back."""
    late = {law: np.max(np.abs(r.e[:, r.t > 5])) for law, r in default_results.items()}
    assert late["ct"] < 1e-10          # the solver's floor: the exact error is ~1e-21
    assert 1e-5 < late["ct-gravity"] < 1e-3
    assert late["pd-gravity"] > 5 * late["ct-gravity"]
    assert late["pid"] < late["pd-gravity"]


def test_result_fields_and_shapes(default_results):
    r = default_results["pid"]
    assert r.law.name == "pid" and isinstance(r.scenario, tc.Scenario)
    for name in ("q", "dq", "q_desired", "dq_desired", "e", "de", "tau", "eps"):
        assert getattr(r, name).shape == (2, 1000), name
    np.testing.assert_allclose(r.e, r.q_desired - r.q, atol=1e-15)
    q_d, dq_d, _ = tc.Sinusoid().desired(r.t)
    np.testing.assert_allclose(r.q_desired, q_d, atol=1e-15)
    np.testing.assert_allclose(r.q[:, 0], [0.1, 0.0])
    assert r.response.time.shape == (1000,)
    assert not r.diverged and r.diverged_at is None and r.nfev > 100
    assert r.tool.shape == (2, 1000)


def test_overrides_are_applied_and_checked():
    r = tc.simulate("pd-gravity", tf=2.0, samples=21, kv=30)
    assert r.t[-1] == 2.0 and r.t.size == 21 and r.scenario.kv == 30.0
    with pytest.raises(tc.ParameterError, match="did you mean 'kp'"):
        tc.simulate("ct", kpp=3)
    with pytest.raises(tc.ParameterError, match="samples"):
        tc.simulate("ct", samples=1)


def test_csv_has_the_documented_columns_at_full_precision(tmp_path, default_results):
    for law in ("ct", "pid"):
        r = default_results[law]
        path = tmp_path / f"{law}.csv"
        r.to_csv(path)
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        header = ["t", "q1", "q2", "dq1", "dq2", "q1d", "q2d", "e1", "e2", "tau1", "tau2"]
        assert rows[0] == header + (["eps1", "eps2"] if law == "pid" else [])
        data = np.array(rows[1:], dtype=float)
        assert data.shape == (1000, len(rows[0]))
        np.testing.assert_array_equal(data[:, 0], r.t)
        np.testing.assert_array_equal(data[:, 1:3].T, r.q)
        np.testing.assert_array_equal(data[:, 9:11].T, r.tau)
        if law == "pid":
            np.testing.assert_array_equal(data[:, 11:].T, r.eps)
        assert not list(tmp_path.glob("*.part"))


def _watched(monkeypatch, law, **overrides):
    """The run made with the watch event from its first step (the guard gives up at once)."""
    with monkeypatch.context() as patch:
        patch.setattr(tc.simulation, "_GUARD_SHARE", 0.0)
        return tc.simulate(law, **overrides)


@pytest.mark.parametrize("law", LAW_NAMES)
def test_a_guarded_run_is_the_watched_run_to_the_last_bit(law, default_results, monkeypatch):
    """Without a solver event the steps are the same: same samples, same call count."""
    fast, watched = default_results[law], _watched(monkeypatch, law)
    assert fast.status == watched.status == "ok"
    for name in ("t", "q", "dq", "e", "tau"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(watched, name))
    assert fast.nfev == watched.nfev


@pytest.mark.parametrize("overrides", [
    {"ki": 2500.0},                         # diverges: the error bound
    {"ki": 1e8, "tf": 1.0, "samples": 101},  # diverges: the state bound
    {"max_steps": 500},                     # the budget
], ids=["error", "state", "budget"])
def test_a_run_near_a_bound_ends_as_the_watched_run(overrides, monkeypatch):
    fast, watched = tc.simulate("pid", **overrides), _watched(monkeypatch, "pid", **overrides)
    assert (fast.status, fast.stop_reason, fast.diverged_at, fast.nfev) == \
        (watched.status, watched.stop_reason, watched.diverged_at, watched.nfev)
    np.testing.assert_array_equal(fast.q, watched.q)


@pytest.mark.parametrize("ki", [2500.0, 6000.0])
def test_unstable_integral_gain_is_reported_as_divergence(ki):
    """Ki > Kp Kv = 2000: the arm loses the reference within the default 10 s."""
    r = tc.simulate("pid", ki=ki)
    assert r.diverged and 0 < r.diverged_at < 10.0
    assert r.t[-1] <= r.diverged_at
    assert np.all(np.isfinite(r.q)) and r.q.shape[1] == r.t.size < 1000
    # Stopped where the error had grown half a turn beyond its start:
    # |e0| + |de0|/sqrt(Kp) = 0.1 + 0.1 pi / 10.
    assert np.max(np.abs(r.e[:, -1])) == pytest.approx(np.pi + 0.1 + 0.01 * np.pi, abs=0.3)
    assert np.max(np.abs(r.e[:, :10])) < 0.2
    assert "half a turn" in r.divergence_reason


def test_run_to_the_state_bound_says_so():
    """Ki = 1e8: poles near +230 1/s, rates pass 1000 rad/s before angles pass pi."""
    r = tc.simulate("pid", ki=1e8, tf=1.0, samples=101)
    limit, _ = tc.simulation.divergence_bounds(r.scenario)
    assert 1000 < limit < 1100  # the limit scales with the run: ~1018 here
    assert r.diverged and f"passed {limit:.4g}" in r.divergence_reason


def test_large_initial_rate_error_of_a_stable_loop_is_not_divergence():
    """ct from dq0 = 500 rad/s: e swings out ~18 rad and back, as e'' + 20 e' + 100 e = 0 says."""
    r = tc.simulate("ct", x0=(0.0, 0.1, 500.0, 0.0), tf=2.0, samples=201)
    assert not r.diverged
    assert np.max(np.abs(r.e)) > 15 and np.max(np.abs(r.e[:, -1])) < 1e-3


def test_initial_state_beyond_the_divergence_limit_is_rejected():
    with pytest.raises(tc.ParameterError, match=r"x0\[0\] = 1e\+300 is beyond"):
        tc.simulate("ct", x0=(1e300, 0, 0, 0))


def test_large_initial_error_alone_is_not_divergence():
    r = tc.simulate("ct", x0=(3.0, -2.5, 0.0, 0.0), tf=2.0, samples=201)
    assert not r.diverged and np.max(np.abs(r.e[:, -1])) < 1e-3


def test_just_below_the_stability_limit_converges():
    r = tc.simulate("pid", ki=1500.0, tf=10.0, samples=201)
    assert not r.diverged


@pytest.mark.parametrize("ki,status", [(1900.0, "ok"), (1980.0, "ok"), (2050.0, "unstable"),
                                       (2200.0, "unstable")])
def test_a_growing_error_is_unstable_on_the_far_side_of_the_ki_limit(ki, status):
    """Past Ki = Kp Kv = 2000 the error grows before it crosses any bound: the
    run reaches tf, and is called unstable, not ok."""
    result = tc.simulate("pid", ki=ki)
    assert result.status == status
    before, last = tc.simulation.error_envelopes(result.t, result.e, result.scenario.trajectory)
    assert (last > 1.02 * before) == (status == "unstable")
    if status == "unstable":
        assert "grows" in result.reason and not result.diverged
        assert result.stopped_at is None and len(result.t) == result.scenario.samples


def test_settled_runs_of_every_kind_are_ok():
    for law, changes in [("ct", {}), ("pd", {"trajectory": tc.Quintic()}),
                         ("pid", {"trajectory": tc.Circle()}), ("pid", {"tau_max": (40, 15)}),
                         ("adaptive", {"payload": 1.0}), ("ct", {"sample_period": 0.01})]:
        assert tc.simulate(law, **changes).status == "ok", (law, changes)
