"""``tc.sweep``: rows against single simulations, the grid, workers, Dask, files.

Runs are short (1 s, 51 samples) and grids small: what is under test is
that a sweep runs exactly the simulations it claims, in worker processes
and on a Dask cluster as in this process.
"""

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl import forked, sweeps

SHORT = tc.Scenario().replace(tf=1.0, samples=51)

def _comparable(row):
    """The columns that must agree between two runs of the same point: all but time."""
    return {k: v for k, v in row.items() if k != "wall_time"}


def _flat_metrics(result):
    """``result.metrics()`` as the columns of a row: ``peak_torque`` as two, ..."""
    flat = {}
    for name, value in result.metrics().items():
        if isinstance(value, tuple):
            flat |= {f"{name}{joint + 1}": v for joint, v in enumerate(value)}
        else:
            flat[name] = value
    assert "peak_torque1" in flat and "peak_torque2" in flat
    return flat


def _assert_rows_equal(left, right):
    assert left.keys() == right.keys()
    for name in left:
        a, b = left[name], right[name]
        if isinstance(a, float) and math.isnan(a):
            assert isinstance(b, float) and math.isnan(b), name
        else:
            assert a == b, name


# -- rows against single simulations -----------------------------------------------

@pytest.fixture(scope="module")
def pid_sweep():
    """pid over a gain and an arm parameter (in this process: worker processes
    are under test below, with a law sent by value, on Dask, and in
    test_cli_sweep.py)."""
    return tc.sweep("pid", {"ki": [0.0, 800.0], "m2": [1.0, 1.6]}, SHORT, n_jobs=1)


def test_rows_equal_single_simulations_for_a_gain_and_an_arm_parameter(pid_sweep):
    assert len(pid_sweep) == 4
    assert [(row["ki"], row["m2"]) for row in pid_sweep.rows] == \
        [(0.0, 1.0), (0.0, 1.6), (800.0, 1.0), (800.0, 1.6)]
    for row in pid_sweep.rows:
        single = tc.simulate("pid", SHORT, ki=row["ki"], m2=row["m2"])
        for name, value in _flat_metrics(single).items():
            assert row[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name
        assert row["nfev"] == single.nfev
        assert row["diverged"] is False and row["status"] == "ok" and row["reason"] == ""
        assert math.isnan(row["diverged_at"]) and row["wall_time"] > 0


def test_each_swept_parameter_changes_the_run(pid_sweep):
    error = pid_sweep.column("max_error_last_half").reshape(2, 2)  # [ki, m2]
    assert np.all(np.abs(np.diff(error, axis=0)) > 1e-6)   # Ki acts
    assert np.all(np.abs(np.diff(error, axis=1)) > 1e-6)   # so does the payload m2


def test_model_parameters_change_only_what_the_controller_believes():
    """ct with a wrong model_m2 no longer tracks exactly; with m2 = model_m2 it does."""
    result = tc.sweep("ct", {"model_m2": [1.0, 1.5]}, SHORT, n_jobs=1)
    exact, wrong = result.rows
    single = tc.simulate("ct", SHORT, model=tc.ArmParams(m2=1.5))
    for name, value in _flat_metrics(single).items():
        assert wrong[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name
    # (s + 10)^2 has brought the exact loop's error from 0.1 rad to ~1e-4 rad.
    assert exact["final_error"] < 1e-3 and wrong["final_error"] > 10 * exact["final_error"]


def test_one_diagram_serves_every_point_of_a_sweep(monkeypatch):
    from twolink_ctl import diagram

    built = []
    real = diagram.closed_loop

    def counting(*args, **kwargs):
        built.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(diagram, "closed_loop", counting)
    result = tc.sweep("pd-gravity", {"kp": [50.0, 100.0, 200.0]}, SHORT, n_jobs=1)
    assert len(result) == 3 and len(built) == 1
    # ... and the numbers still come from each point, not from the first.
    for row in result.rows:
        single = tc.simulate("pd-gravity", SHORT, kp=row["kp"])
        assert row["max_error"] == pytest.approx(single.metrics()["max_error"], rel=1e-12)


def test_a_diverging_point_is_a_row_that_says_so():
    result = tc.sweep("pid", {"ki": [500.0, 1e5]}, SHORT, n_jobs=1)
    stable, unstable = result.rows
    assert stable["status"] == "ok" and not stable["diverged"]
    assert unstable["status"] == "diverged" and unstable["diverged"] is True
    assert 0 < unstable["diverged_at"] < SHORT.tf
    assert "tracking error" in unstable["reason"] or "state" in unstable["reason"]
    assert result.column("diverged").tolist() == [False, True]


def test_a_run_out_of_budget_is_stopped_not_lost():
    result = tc.sweep("ct", {"kp": [100.0]}, SHORT.replace(max_steps=100), n_jobs=1)
    (row,) = result.rows
    assert row["status"] == "stopped" and "small steps" in row["reason"]


def test_progress_reports_each_point():
    calls = []
    tc.sweep("ct", {"kv": [15.0, 20.0, 25.0]}, SHORT, n_jobs=1,
             progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 3), (2, 3), (3, 3)]


# -- linearised columns ---------------------------------------------------------

def test_analyze_gives_the_textbook_poles_and_the_ki_limit():
    """At rest with exact knowledge pid's error obeys s^3 + Kv s^2 + Kp s + Ki per joint."""
    result = tc.sweep("pid", {"kp": [100.0, 200.0], "kv": [20.0, 8.0]}, SHORT,
                      n_jobs=1, analyze=True)
    for row in result.rows:
        roots = np.roots([1.0, row["kv"], row["kp"], SHORT.ki])
        assert row["max_real_part"] == pytest.approx(roots.real.max(), abs=1e-6)
        zeta = -roots.real / np.abs(roots)
        assert row["min_damping"] == pytest.approx(zeta.min(), abs=1e-6)
        assert row["ki_limit"] == pytest.approx(row["kp"] * row["kv"], rel=1e-5)


def test_analyze_for_a_law_without_integral_action():
    result = tc.sweep("ct", {"kp": [100.0]}, SHORT, n_jobs=1, analyze=True)
    (row,) = result.rows
    assert row["max_real_part"] == pytest.approx(-10.0, abs=1e-4)   # (s + 10)^2
    assert "ki_limit" not in result.columns


def test_points_given_one_by_one_run_as_given():
    """Draws that are no product (a Monte Carlo study) go in as a list of points."""
    draws = [{"m1": 1.1, "m2": 0.9}, {"m1": 0.95, "m2": 1.2}, {"m1": 1.0, "m2": 1.0}]
    result = tc.sweep("pd-gravity", draws, SHORT, n_jobs=1)
    assert result.parameters == ("m1", "m2") and result.grid is None
    for row, draw in zip(result.rows, draws, strict=True):
        assert (row["m1"], row["m2"]) == (draw["m1"], draw["m2"])
        single = tc.simulate("pd-gravity", SHORT, **draw)
        assert row["rms_error"] == pytest.approx(single.metrics()["rms_error"], rel=1e-12)


# -- the grid and its errors ------------------------------------------------------

def test_grid_points_are_the_cartesian_product_last_fastest():
    points = sweeps.grid_points({"kp": [1, 2], "m2": [3, 4, 5]})
    assert [(p["kp"], p["m2"]) for p in points] == \
        [(1, 3), (1, 4), (1, 5), (2, 3), (2, 4), (2, 5)]
    assert sweeps.grid_points({"ki": 7}) == [{"ki": 7.0}]


@pytest.mark.parametrize("grid,words", [
    ({"kii": [1.0]}, "cannot sweep 'kii' (did you mean 'ki'?)"),
    ({"modle_m2": [1.0]}, "did you mean 'model_m2'"),
    ({"kp": []}, "no values to sweep"),
    ({"kp": ["x"]}, "kp[0] must be a number"),
    ({"kp": [float("nan")]}, "must be finite"),
    ({}, "at least one parameter"),
    ([("kp", [1.0])], "maps parameter names"),
    ({"m2": [1.0, -1.0]}, "m2"),
    ({"a": [1.0], "b": [2.0]}, "cannot sweep 'a'"),
    ([], "no points to sweep"),
    ([{"m1": 1.0}, {"m2": 1.0}], "point 1 does not give the same parameters"),
    ([{"m1": 1.0}, {"m1": "heavy"}], "grid[1].m1 must be a number"),
    ("m1", "maps parameter names"),
])
def test_bad_grids_are_one_line_parameter_errors(grid, words):
    with pytest.raises(tc.ParameterError) as caught:
        tc.sweep("pid", grid, SHORT, n_jobs=1)
    assert words in str(caught.value) and "\n" not in str(caught.value)


def test_too_many_points_are_refused_before_anything_runs():
    grid = {"kp": np.linspace(1, 2, 1001), "kv": np.linspace(1, 2, 1001)}
    with pytest.raises(tc.ParameterError, match="1,002,001 points"):
        tc.sweep("pid", grid, SHORT)


def test_unknown_law_backend_and_scenario():
    with pytest.raises(tc.ParameterError, match="did you mean 'pid'"):
        tc.sweep("pidd", {"kp": [1.0]}, SHORT)
    with pytest.raises(tc.ParameterError, match="did you mean 'dask'"):
        tc.sweep("pid", {"kp": [1.0]}, SHORT, backend="dusk")
    with pytest.raises(tc.ParameterError, match="scenario must be a Scenario"):
        tc.sweep("pid", {"kp": [1.0]}, {"tf": 1})


# -- the result ------------------------------------------------------------------

def test_csv_holds_every_row_at_full_precision(pid_sweep, tmp_path):
    path = pid_sweep.to_csv(tmp_path / "sweep.csv")
    with open(path, newline="") as stream:
        header, *lines = list(csv.reader(stream))
    assert tuple(header) == pid_sweep.columns
    assert header[:2] == ["ki", "m2"] and header[-2:] == ["wall_time", "reason"]
    assert "peak_torque1" in header and "peak_torque2" in header
    assert [f.name for f in tmp_path.iterdir()] == ["sweep.csv"]   # no temporary left
    for line, row in zip(lines, pid_sweep.rows, strict=True):
        for text, name in zip(line, header):
            value = row[name]
            if isinstance(value, bool):
                assert text == str(value)
            elif isinstance(value, float) and math.isnan(value):
                assert text == "nan"
            elif isinstance(value, (int, float)):
                assert float(text) == value, name   # repr round-trips exactly
            else:
                assert text == value


def test_columns_as_arrays_and_a_helpful_miss(pid_sweep):
    assert pid_sweep.column("ki").dtype == float
    assert pid_sweep.column("status").tolist() == ["ok"] * 4
    assert pid_sweep.parameters == ("ki", "m2")
    with pytest.raises(tc.ParameterError, match="did you mean 'max_error'"):
        pid_sweep.column("max_eror")


def test_to_pandas(pid_sweep, monkeypatch):
    pandas = pytest.importorskip("pandas")
    frame = pid_sweep.to_pandas()
    assert isinstance(frame, pandas.DataFrame)
    assert tuple(frame.columns) == pid_sweep.columns and len(frame) == 4
    np.testing.assert_array_equal(frame["max_error"].to_numpy(),
                                  pid_sweep.column("max_error"))
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="needs pandas, which is not installed"):
        pid_sweep.to_pandas()


# -- where the points run ------------------------------------------------------------

def test_forked_loky_and_thread_workers_give_the_serial_rows(pid_sweep):
    import joblib

    grid = {"ki": [0.0, 800.0], "m2": [1.0, 1.6]}
    expected = "fork" if forked.fork_is_safe() else "loky"
    runs = {expected: tc.sweep("pid", grid, SHORT, n_jobs=2),
            "loky": tc.sweep("pid", grid, SHORT, n_jobs=2, backend="loky")}
    sweeps.stop_workers()
    with joblib.parallel_config(backend="threading"):   # a caller's choice is kept
        runs["threading"] = tc.sweep("pid", grid, SHORT, n_jobs=2)
    assert pid_sweep.backend == "sequential"
    for backend, result in runs.items():
        assert result.backend == backend
        for left, right in zip(result.rows, pid_sweep.rows, strict=True):
            _assert_rows_equal(_comparable(left), _comparable(right))


class _CountingLock:
    """A lock that counts its turns."""

    def __init__(self):
        import threading

        self._lock, self.turns = threading.RLock(), 0

    def __enter__(self):
        self._lock.acquire()
        self.turns += 1

    def __exit__(self, *exc):
        self._lock.release()


def test_before_scipy_1_17_lsoda_runs_take_turns_on_threads(pid_sweep, monkeypatch):
    # SciPy's LSODA could not run in two threads at once before 1.17: a
    # sweep on threads made every point fail with IntegratorConcurrencyError.
    import threading

    import joblib
    import scipy.integrate

    from twolink_ctl import simulation

    monkeypatch.setattr(simulation.scipy, "__version__", "1.13.1")
    assert simulation._scipy_before(1, 17)
    for newer in ("1.17.0", "1.18.0.dev0+1234", "2.0.0"):
        monkeypatch.setattr(simulation.scipy, "__version__", newer)
        assert not simulation._scipy_before(1, 17)

    solve_ivp, guard = scipy.integrate.solve_ivp, threading.Lock()
    running = {"now": 0, "most": 0}

    def watched_solve_ivp(*args, **kwargs):
        with guard:
            running["now"] += 1
            running["most"] = max(running["most"], running["now"])
        try:
            return solve_ivp(*args, **kwargs)
        finally:
            with guard:
                running["now"] -= 1

    monkeypatch.setattr(scipy.integrate, "solve_ivp", watched_solve_ivp)
    turns = _CountingLock()
    monkeypatch.setattr(simulation, "_LSODA_TURNS", turns)
    grid = {"ki": [0.0, 800.0, 0.0, 800.0], "m2": [1.0, 1.6]}
    with joblib.parallel_config(backend="threading"):
        result = tc.sweep("pid", grid, SHORT, n_jobs=2)
    assert turns.turns == len(result) == 8 and running["most"] == 1
    serial = {(row["ki"], row["m2"]): row for row in pid_sweep.rows}
    for row in result.rows:
        _assert_rows_equal(_comparable(row), _comparable(serial[row["ki"], row["m2"]]))
    rk45 = tc.sweep("pid", {"ki": [0.0]}, SHORT.replace(method="RK45"), n_jobs=1)
    assert turns.turns == 8 and not rk45.rows[0]["reason"]      # other methods: no turns


def test_workers_are_forked_only_where_that_is_safe():
    import threading

    if not forked.fork_is_safe():
        pytest.skip("forking is not safe in this process")
    assert sweeps.backend_for(None, 2) == "fork" and sweeps.backend_for("fork", 1) == "sequential"
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:   # a lock the other thread holds at a fork would stay held in the child
        assert not forked.fork_is_safe()
        assert sweeps.backend_for(None, 2) == sweeps.backend_for("fork", 2) == "loky"
    finally:
        stop.set()
        other.join()
    assert sweeps.backend_for(None, -1) == ("fork" if forked.cpu_count() > 1
                                            else "sequential")


def _torque_that_fails_at_a_high_gain(signals, model, gains):
    if gains.kp > 150.0:
        raise LookupError("no torque for this point")
    return gains.kp * signals["e"] + gains.kv * signals["de"]


def test_a_point_that_raises_is_a_failed_row_and_the_workers_are_joined():
    import multiprocessing

    if not forked.fork_is_safe():
        pytest.skip("forking is not safe in this process")
    law = tc.Law("fails", _torque_that_fails_at_a_high_gain, reads=("e", "de"))
    before = set(multiprocessing.active_children())
    result = tc.sweep(law, {"kp": [100.0, 120.0, 200.0] + [100.0] * 7}, SHORT, n_jobs=2)
    assert result.column("status").tolist() == ["ok", "ok", "failed"] + ["ok"] * 7
    assert "no torque for this point" in result.rows[2]["reason"]
    assert set(multiprocessing.active_children()) == before   # joined


# -- laws of one's own, in process workers ------------------------------------------

_SCRIPT = '''
import json, sys
import twolink_ctl as tc

def torque(signals, model, gains):
    """PD with gravity compensation, written out in a script (law pd's equations)."""
    return gains.kp * signals["e"] + gains.kv * signals["de"] + \\
        tc.gravity_torque(signals["q"], model)

law = tc.Law("script-pd", torque, reads=("q", "e", "de"))

if __name__ == "__main__":
    short = tc.Scenario().replace(tf=0.5, samples=11)
    grid = {"kp": [100.0, 300.0]}
    from_script = tc.sweep(law, grid, short, n_jobs=2)
    from_file = tc.sweep(sys.argv[1] + ":law", grid, short, n_jobs=2)
    json.dump([from_script.column("max_error").tolist(),
               from_file.column("max_error").tolist()], sys.stdout)
'''


def test_laws_from_a_script_and_from_a_file_run_in_worker_processes(tmp_path):
    """cloudpickle carries both to the workers, by value."""
    script = tmp_path / "my_sweep.py"
    script.write_text(_SCRIPT)
    law_file = tmp_path / "my_law.py"
    law_file.write_text(_SCRIPT.split("if __name__")[0])
    done = subprocess.run([sys.executable, str(script), str(law_file)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    from_script, from_file = json.loads(done.stdout)
    expected = [tc.simulate("pd", tf=0.5, samples=11, kp=kp).metrics()["max_error"]
                for kp in (100.0, 300.0)]
    assert from_script == pytest.approx(expected, rel=1e-12)
    assert from_file == pytest.approx(expected, rel=1e-12)


# -- Dask ------------------------------------------------------------------------

def test_on_a_local_dask_cluster_the_rows_equal_the_serial_ones():
    distributed = pytest.importorskip("distributed")
    grid = {"kp": [100.0, 150.0], "ki": [0.0, 600.0]}
    serial = tc.sweep("pid", grid, SHORT, n_jobs=1)
    # Any free port for the dashboard (None would mean 8787, which the
    # robustness lesson's cluster may hold in the other test worker).
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client, \
            distributed.get_task_stream(client) as tasks:
        on_dask = tc.sweep("pid", grid, SHORT, backend="dask")
    assert len(tasks.data) > 0       # the work was done by the cluster's workers
    assert len(on_dask) == len(serial) == 4
    for left, right in zip(on_dask.rows, serial.rows):
        _assert_rows_equal(_comparable(left), _comparable(right))


def test_dask_without_a_client_or_without_dask(monkeypatch):
    distributed = pytest.importorskip("distributed")
    with pytest.raises(ValueError):
        distributed.get_client()      # the test needs no client around
    with pytest.raises(tc.ParameterError, match="needs a running distributed.Client"):
        tc.sweep("pid", {"kp": [1.0]}, SHORT, backend="dask")
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ImportError, match=r"pip install 'twolink_ctl\[dask\]'"):
        tc.sweep("pid", {"kp": [1.0]}, SHORT, backend="dask")
