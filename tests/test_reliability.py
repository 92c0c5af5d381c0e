"""Hostile cases for the three commands and the API: signals to the process
group, laws that end their worker, failed forks, planted locks, silent Dask
peers, laws that raise, bad API arguments.

The signal cases start the real entry point in a session of its own
(``start_new_session=True``) and signal the whole group (``os.killpg``),
as ``timeout``, ``kill -- -PGID`` and systemd do; then check the exit
status, the one line on stderr, that no process of the group is left, that
the folder holds no debris and a true record.
"""

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

import twolink_ctl as tc
from conftest import run_command
from twolink_ctl import forked
from twolink_ctl.cli import output

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX processes and signals")

QUICK = ["--tf", "0.3", "--samples", "16", "--no-plots"]

EXIT_FOR = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
WORDS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated (SIGTERM)",
         signal.SIGHUP: "stopped: the terminal hung up (SIGHUP)"}


_started = []


@pytest.fixture(autouse=True)
def _nothing_left_running():
    yield
    while _started:   # a test that failed half-way: its command is killed
        process = _started.pop()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.communicate()


def command(module, *argv, cwd):
    """``python -m twolink_ctl.MODULE ARGV`` in a session of its own."""
    _started.append(subprocess.Popen(
        [sys.executable, "-m", f"twolink_ctl.{module}", *map(str, argv)], cwd=cwd,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        env={**os.environ, "MPLBACKEND": "Agg"}))
    return _started[-1]


def finished(process, timeout=60):
    """``(status, stdout, stderr)``; the whole group is killed if it hangs."""
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        stdout, stderr = process.communicate()
        raise AssertionError(f"hung; stderr so far: {stderr!r}") from None
    return process.returncode, stdout, stderr


#: ``main(argv)`` of a command in this process: ``(status, stdout, stderr)``.
run_here = run_command


def group(pgid):
    """The live processes of process group `pgid` (zombies are not counted)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def wait_for(condition, timeout=60):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.05)
    raise AssertionError("timed out")


def no_debris(folder):
    left = [p.name for p in Path(folder).iterdir() if p.name.startswith(".")]
    assert left == []


def record(folder):
    return json.loads((Path(folder) / "run.json").read_text())


def law_file(tmp_path, body, name="hostile.py"):
    """``FILE.py:law``: a PD law whose torque first runs `body` (indented by 4)."""
    path = tmp_path / name
    path.write_text("import multiprocessing, os, sys\n"
                    "import twolink_ctl as tc\n\n"
                    "def torque(signals, model, gains):\n"
                    + textwrap.indent(textwrap.dedent(body), "    ")
                    + "    return gains.kp * signals['e'] + gains.kv * signals['de']\n\n"
                    "law = tc.Law('hostile', torque, reads=('e', 'de'))\n")
    return f"{path}:law"


# -- 1: a signal to the whole group while a worker idles ---------------------------------

@pytest.mark.parametrize("module,argv,signum", [
    ("simulate", ["--law", "pid", "--tf", "100", "--samples", "101"], signal.SIGTERM),
    ("simulate", ["--law", "pid", "--tf", "100", "--samples", "101"], signal.SIGINT),
    ("analyze", ["--law", "pid", "--times", "400"], signal.SIGHUP),
], ids=["simulate-TERM", "simulate-INT", "analyze-HUP"])
def test_1_a_signal_to_the_group_with_an_idle_worker(tmp_path, module, argv, signum):
    # One law, two workers: one of them has nothing to do when the signal comes.
    process = command(module, *argv, "--jobs", "2", "--out", "r", cwd=tmp_path)
    wait_for(lambda: len(group(process.pid)) == 3 and (tmp_path / "r").exists())
    time.sleep(0.3)
    os.killpg(process.pid, signum)
    status, _, stderr = finished(process)
    assert status == EXIT_FOR[signum]
    assert stderr == f"python -m twolink_ctl.{module}: {WORDS[signum]}\n"
    assert group(process.pid) == []
    no_debris(tmp_path / "r")
    assert record(tmp_path / "r")["status"] == "interrupted"


@pytest.mark.parametrize("signum", [signal.SIGTERM], ids=["TERM"])
def test_1_a_signal_to_the_group_stops_a_sweep_on_forked_workers(tmp_path, signum):
    process = command("sweep", "--ki", "0:1900:3", "--tf", "20", "--jobs", "2", "--no-plots",
                      "--out", "r", cwd=tmp_path)
    wait_for(lambda: len(group(process.pid)) == 3)
    time.sleep(0.5)
    os.killpg(process.pid, signum)
    status, _, stderr = finished(process)
    assert (status, stderr) == (EXIT_FOR[signum], f"python -m twolink_ctl.sweep: {WORDS[signum]}\n")
    assert group(process.pid) == []
    no_debris(tmp_path / "r")
    assert record(tmp_path / "r")["status"] == "interrupted"


# -- 2: a law that ends its worker -------------------------------------------------------

@pytest.mark.parametrize("ending", ["sys.exit(3)", "os._exit(0)"])
def test_2_a_law_that_ends_its_worker_is_one_line_and_exit_1(tmp_path, ending):
    law = law_file(tmp_path, f"if multiprocessing.parent_process():   # in a worker\n"
                             f"    {ending}\n")
    process = command("simulate", "--law", law, "--law", "ct", *QUICK, "--jobs", "2",
                      "--out", "r", cwd=tmp_path)
    status, _, stderr = finished(process)
    assert status == 1
    assert len(stderr.splitlines()) == 1, stderr
    # sys.exit() is the law's failure, named with its line; os._exit() takes
    # the worker with it.
    assert ("SystemExit: 3" if ending.startswith("sys") else "worker process") in stderr
    assert group(process.pid) == []
    no_debris(tmp_path / "r")
    assert record(tmp_path / "r")["status"] == "failed"


# -- 3: workers capped by the tasks; a fork that fails -----------------------------------

def test_3_never_more_workers_than_points(monkeypatch):
    if not forked.fork_is_safe():
        pytest.skip("workers are forked only on Linux with no other thread")
    started = []
    real = forked.WorkerPool.__init__

    def counted(self, processes, *args, **kwargs):
        started.append(processes)
        real(self, processes, *args, **kwargs)

    monkeypatch.setattr(forked.WorkerPool, "__init__", counted)
    short = tc.Scenario().replace(tf=0.2, samples=11)
    result = tc.sweep("pid", {"ki": [0, 1]}, short, n_jobs=1000, backend="fork")
    assert started == [2] and len(result) == 2


def test_3_a_fork_that_fails_is_one_line_and_leaves_no_worker():
    if not forked.fork_is_safe():
        pytest.skip("workers are forked only on Linux with no other thread")
    # In a child, so that the patched fork and the limit stay there.
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        message = "no error"
        try:
            real, forks = os.fork, []

            def fork():
                if len(forks) == 3:
                    raise BlockingIOError(11, "Resource temporarily unavailable")
                forks.append(1)
                return real()

            os.fork = fork
            tc.sweep("pid", {"ki": range(8)}, tc.Scenario().replace(tf=0.2, samples=11),
                     n_jobs=8, backend="fork")
        except tc.SimulationError as err:
            message = str(err)
        except BaseException as err:  # noqa: BLE001 - the test reads it
            message = f"{type(err).__name__}: {err}"
        os.write(write, f"{message}\n{len(forked.multiprocessing.active_children())}".encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as stream:
        message, children = stream.read().splitlines()
    os.waitpid(pid, 0)
    assert message == ("cannot start 8 worker processes: Resource temporarily unavailable "
                       "(ask for fewer jobs)")
    assert children == "0"


_FORK_FAILS_AFTER_ONE = """\
import os, sys
real, forks = os.fork, []

def fork():
    if forks:
        raise BlockingIOError(11, "Resource temporarily unavailable")
    forks.append(1)
    return real()

os.fork = fork
from twolink_ctl.cli.{module} import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("module,argv,workers", [
    ("simulate", ["--law", "ct", "--law", "pd", *QUICK], 2),   # two laws: two workers
    ("sweep", ["--ki", "0,100,200", *QUICK], 3),
])
def test_3_a_fork_that_fails_in_a_command_is_one_line_and_exit_1(tmp_path, module, argv,
                                                                  workers):
    if not forked.fork_is_safe():
        pytest.skip("workers are forked only on Linux with no other thread")
    _started.append(subprocess.Popen(
        [sys.executable, "-c", _FORK_FAILS_AFTER_ONE.format(module=module), *argv,
         "--jobs", "4", "--out", "r"], cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, start_new_session=True))
    status, _, stderr = finished(_started[-1])
    assert status == 1
    assert stderr.splitlines()[-1].endswith(
        f"error: cannot start {workers} worker processes: Resource temporarily unavailable "
        "(ask for fewer jobs)"), stderr
    assert "Traceback" not in stderr
    assert group(_started[-1].pid) == []
    no_debris(tmp_path / "r")
    assert record(tmp_path / "r")["status"] == "failed"


def test_3_a_process_limit_on_the_command_is_one_line(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("RLIMIT_NPROC does not bind root (the machine runs the tests as root)")
    import resource

    used = len([p for p in Path("/proc").iterdir() if p.name.isdigit()])

    def limited():
        resource.setrlimit(resource.RLIMIT_NPROC, (used + 3, used + 3))

    process = subprocess.Popen(
        [sys.executable, "-m", "twolink_ctl.sweep", "--ki", "0,100", *QUICK, "--jobs", "64",
         "--out", "r"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True, preexec_fn=limited)
    status, _, stderr = finished(process)
    assert status in (0, 1) and len(stderr.splitlines()) <= 1
    assert group(process.pid) == []


# -- 7: a planted lock -------------------------------------------------------------------

def test_7_a_symlinked_lock_is_refused_and_its_target_untouched(tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / output.LOCK_NAME).symlink_to(notes)
    status, stdout, stderr = run_here("simulate", "--law", "ct", *QUICK,
                                      "--out", tmp_path / "r")
    assert status == 2 and stdout == ""
    assert stderr.splitlines()[-1].endswith(
        f"{output.LOCK_NAME} is not a plain file of its own (a link?); remove it if "
        "no run is using the folder")
    assert notes.read_text() == "my notes\n"


def test_7_a_hard_linked_lock_is_refused_and_its_target_untouched(tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    (tmp_path / "r").mkdir()
    os.link(notes, tmp_path / "r" / output.LOCK_NAME)
    status, _, stderr = run_here("simulate", "--law", "ct", *QUICK, "--out",
                                 tmp_path / "r")
    assert status == 2 and "is not a plain file of its own" in stderr
    assert notes.read_text() == "my notes\n"


@pytest.mark.parametrize("token", ["", "x", ".*", 42])
def test_7_a_planted_stale_lock_removes_no_one_elses_file(tmp_path, token):
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / output.LOCK_NAME).write_text(json.dumps({"pid": 1, "token": token}))
    others = [folder / ".ct.csv..part", folder / ".notes.x.part", folder / ".a.1-0badf00d.part"]
    for path in others:
        path.write_text("someone else's")
    status, _, _ = run_here("simulate", "--law", "ct", *QUICK, "--out", tmp_path / "r")
    assert status == 0
    assert all(path.read_text() == "someone else's" for path in others)


# -- 5 and 11: a Dask peer that accepts and never answers, or answers nonsense -----------

def _peer(reply):
    """A listening socket on 127.0.0.1 that accepts, sends `reply`, and then sleeps."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    held = []

    def serve():
        while True:
            try:
                connection, _ = server.accept()
            except OSError:
                return
            held.append(connection)
            if reply:
                connection.sendall(reply)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()

    def close():
        # close() alone leaves the thread in accept() for ever, and a thread
        # left running makes the later commands' workers start by spawn
        # instead of fork (forked.fork_is_safe): shutdown() wakes it.
        with contextlib.suppress(OSError):
            server.shutdown(socket.SHUT_RDWR)
        server.close()
        thread.join(timeout=10)
        for connection in held:
            connection.close()

    return server, close


@pytest.mark.parametrize("reply", [
    b"", (1).to_bytes(8, "little") + (2 ** 62).to_bytes(8, "little")],
    ids=["silent", "huge-frame"])
def test_5_11_a_peer_that_is_no_scheduler_is_one_line_exit_2_within_the_timeout(
        tmp_path, reply):
    pytest.importorskip("distributed")
    server, close = _peer(reply)
    try:
        started = time.monotonic()
        process = command("sweep", "--ki", "0,100", *QUICK, "--dask",
                          f"tcp://127.0.0.1:{server.getsockname()[1]}", "--dask-timeout", "1",
                          "--out", "r", cwd=tmp_path)
        status, stdout, stderr = finished(process, timeout=60)
        took = time.monotonic() - started
    finally:
        close()
    assert status == 2, stderr
    assert len(stderr.splitlines()) == 2 and "no Dask scheduler answers there" in stderr
    assert took < 15
    assert not (tmp_path / "r").exists()


# -- 4: a law of one's own on a scheduler in another process ------------------------------

_CLUSTER = """\
import sys, time
from distributed import LocalCluster
cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                       protocol="tcp", host="127.0.0.1", dashboard_address=":0")
print(cluster.scheduler_address, flush=True)
sys.stdin.read()
"""


def test_4_a_law_file_travels_by_value_to_a_scheduler_in_another_process(tmp_path):
    pytest.importorskip("distributed")
    cluster = subprocess.Popen([sys.executable, "-c", _CLUSTER], cwd="/", stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                               start_new_session=True)
    _started.append(cluster)
    address = cluster.stdout.readline().strip()
    law = law_file(tmp_path, "pass\n")
    status, stdout, stderr = finished(command(
        "sweep", "--law", law, "--kp", "64,100", *QUICK, "--dask", address,
        "--dask-timeout", "20", "--out", "r", cwd=tmp_path), timeout=90)
    assert (status, stderr) == (0, ""), stderr
    assert "2 points: 2 ok" in stdout
    assert record(tmp_path / "r")["sweep"]["backend"] == "dask"


# -- 9: a law that raises in a sweep ----------------------------------------------------------

@pytest.mark.parametrize("jobs", ["1", "2"])
def test_9_a_law_that_raises_is_a_failed_row_with_its_reason(tmp_path, jobs):
    law = law_file(tmp_path, "if gains.kp > 80:\n    {}['missing']\n")
    status, stdout, stderr = run_here("sweep", "--law", law, "--kp", "64,100", *QUICK,
                                      "--jobs", jobs, "--out", tmp_path / "r")
    assert status == 1
    assert "_RemoteTraceback" not in stderr and "Traceback" not in stderr
    assert stderr.splitlines()[0].startswith(
        "python -m twolink_ctl.sweep: error: point kp = 100: failed: law hostile:")
    assert "KeyError" in stderr
    assert "2 points: 1 ok, 1 failed" in stdout
    assert record(tmp_path / "r")["status"] == "failed"


# -- 10: a metric no point can have -------------------------------------------------------

def test_10_a_ki_limit_for_a_law_without_integral_action_is_refused_first(tmp_path):
    status, stdout, stderr = run_here("sweep", "--law", "ct", "--kp", "64,100", *QUICK,
                                      "--analyze", "--metric", "ki_limit",
                                      "--out", tmp_path / "r")
    assert (status, stdout) == (2, "")
    assert stderr.splitlines()[-1].endswith("law ct has no integral action, so no Ki limit "
                                            "(choose a law that reads eps, or another metric)")
    assert not (tmp_path / "r").exists()


def test_10_a_sweep_whose_every_point_failed_writes_its_table_and_exits_1(tmp_path):
    law = law_file(tmp_path, "raise TypeError('never')\n")
    status, stdout, stderr = run_here("sweep", "--law", law, "--kp", "64,100", "--tf", "0.3",
                                      "--samples", "16", "--jobs", "1", "--out", tmp_path / "r")
    assert status == 1 and "Traceback" not in stderr
    assert "2 points: 2 failed" in stdout
    assert (tmp_path / "r" / "sweep.csv").exists()
    assert record(tmp_path / "r")["status"] == "failed"


# -- 19: a gain the law never reads ---------------------------------------------------------

def test_19_sweeping_a_gain_the_law_does_not_use_is_refused(tmp_path):
    status, _, stderr = run_here("sweep", "--law", "ct", "--ki", "0,1000", *QUICK,
                                 "--out", tmp_path / "r")
    assert status == 2
    assert "law ct does not use ki (of kp, kv, ki it uses kp, kv): sweeping it changes " \
        "nothing" in stderr
    with pytest.raises(tc.ParameterError, match="law pd does not use ki"):
        tc.sweep("pd", {"ki": [0, 1]})


# -- 20: the API's arguments ----------------------------------------------------------------

@pytest.mark.parametrize("n_jobs", [0, "2", 1e9, 10 ** 6, True, -5000])
def test_20_a_bad_n_jobs_is_a_parameter_error_with_the_range(n_jobs):
    with pytest.raises(tc.ParameterError, match=r"allowed: a whole number from 1 to 1,024"):
        tc.sweep("pid", {"ki": [0, 1]}, n_jobs=n_jobs)


def test_20_analyze_must_be_true_or_false():
    with pytest.raises(tc.ParameterError, match="analyze must be True or False, got 'yes'"):
        tc.sweep("pid", {"ki": [0, 1]}, n_jobs=1, analyze="yes")


def test_20_a_progress_that_is_no_function_is_refused_before_the_sweep_runs(monkeypatch):
    from twolink_ctl import sweeps

    monkeypatch.setattr(sweeps, "run_point", lambda *args: pytest.fail("the sweep ran"))
    with pytest.raises(tc.ParameterError, match="progress must be a function"):
        tc.sweep("pid", {"ki": [0, 1]}, n_jobs=1, progress=5)


# -- 21: an interrupted run writes its record -------------------------------------------------

def test_21_an_interrupted_sweep_writes_a_true_record(tmp_path):
    # One run per point in two workers (a batch of the 40 ends within the 0.5 s).
    process = command("sweep", "--law", "pid", "--ki", "0:1900:40", "--tf", "3", "--jobs", "2",
                      "--no-batch", "--no-plots", "--out", "r", cwd=tmp_path)
    assert process.stdout.readline().startswith("sweep: law pid, 40 points")
    time.sleep(0.5)
    os.killpg(process.pid, signal.SIGINT)
    status, _, stderr = finished(process)
    assert (status, stderr) == (130, "python -m twolink_ctl.sweep: interrupted\n")
    assert record(tmp_path / "r")["status"] == "interrupted"
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["run.json"]
    assert group(process.pid) == []


def test_21_simulate_jobs_1_stopped_before_its_first_file_writes_a_true_record(tmp_path):
    process = command("simulate", "--law", "pid", "--tf", "100", "--samples", "101",
                      "--jobs", "1", "--out", "r", cwd=tmp_path)
    wait_for(lambda: (tmp_path / "r").exists())
    time.sleep(0.5)
    os.killpg(process.pid, signal.SIGTERM)
    status, _, stderr = finished(process)
    assert (status, stderr) == (143, "python -m twolink_ctl.simulate: terminated (SIGTERM)\n")
    assert record(tmp_path / "r")["status"] == "interrupted"
    no_debris(tmp_path / "r")


# -- 14: where a run out of budget stopped --------------------------------------------------

def test_14_the_summary_says_where_the_solver_stopped_as_the_message_does(tmp_path):
    status, stdout, stderr = run_here("simulate", "--law", "ct", "--amplitude", "1e4", "1e4",
                                      "--period", "0.001", "--max-steps", "300", "--tf", "1",
                                      "--samples", "11", "--no-plots", "--out", tmp_path / "r")
    assert status == 1
    row = next(line for line in stdout.splitlines() if line.startswith("ct "))
    said = stderr.split("law ct stopped at t = ")[1].split(" s")[0]
    assert f"stopped at t = {float(said):.3g} s (--max-steps)" in row
    assert float(said) > 0
