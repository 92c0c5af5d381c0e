"""Robustness: an unknown payload, a torque limit, and a Monte Carlo over the arm.

Example 3.4-1 lets the controller know the arm exactly and the motors give
any torque.  This lesson takes both away, for the laws of the lessons
(:data:`LAWS`: Example 3.4-1's four and ``pd``):

1. **Payload.**  A point mass ``m_p`` at the tool, 0 to 2 kg, that the
   controller is not told of (it believes the nominal arm).  The steady
   tracking error (max |e| over the second half of the run) is measured
   without a torque limit, with one (an ``actuators`` saturation block,
   ``tau_max``), and, for laws with integral action, with the limit and each
   anti-windup mode (``clamp``, ``backcalc``).  The computed-torque laws see
   the payload's gravity as a disturbance, and their error settles near

       e ~ M0(q)^-1 (G(q) - G0(q)) / Kp

   (M0, G0: the controller's model); an integral term removes the constant
   part of it, until the motors cannot give the torque the reference needs.
   There an integrator without anti-windup winds up and the arm is lost.

2. **Monte Carlo.**  N draws of the real arm's m1, m2, a1, a2, each uniform
   within +/-20 % of Example 3.4-1's (a numpy Generator with a random seed
   you can set), the controller believing the nominal arm; the spread of
   the second-half error per law, as a box plot and a table.

Every run is a member of a batch (``twolink_ctl.batch``): the runs of one
diagram, one law with one torque limit and anti-windup mode, are
integrated together, each to its own tolerance; the batches' chunks go to
parallel processes by default, or to a Dask cluster with ``--dask
ADDRESS`` (``--dask local`` starts one here).  A progress line counts the
runs done.

Writes ``payload.png``, ``payload.csv`` (one row per law, limit, anti-windup
mode and payload), ``monte_carlo.png``, ``monte_carlo.csv`` (one row per draw
and law) and ``numbers.json``.

Run:  python examples/robustness.py [--out DIR] [--draws N] [--random-seed S]
      [--jobs N] [--dask ADDRESS] [--quick] [--tf SECONDS] [--show]
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import math
import os
import sys
import time

import numpy as np

import _common
import twolink_ctl as tc
from twolink_ctl.batch import BATCH_METHODS, run_batches
from twolink_ctl.files import atomic_writer
from twolink_ctl.plotting import style

#: Final time of every run [s]: Example 3.4-1's; the second half, 5 s, is
#: five reference cycles after every law's transient has gone.
TF = 10.0

#: Output samples per second: the error's peaks are found to within
#: 1e-3 of their value at 50 samples per reference cycle of 2 s.
SAMPLES_PER_SECOND = 50

#: Each run's solver tolerances (DOP853, its error taken run by run in a
#: batch): a thousand times looser than the default, and still far below
#: every error studied here but exact computed torque's (which then shows
#: this floor).
TOLERANCE = 1e-8

#: ...and under a torque limit, whose kinks in the right-hand side can
#: defeat a step's error estimate: at 1e-8 a run that winds up was 1e-5 rad
#: off (tests/test_robustness.py), at 1e-9 within 1e-9 rad.
LIMITED_TOLERANCE = 1e-9

#: The payloads [kg], and the coarser grid of ``--quick`` (rounded: 0.3,
#: not linspace's 0.30000000000000004, in the tables).
PAYLOADS = np.round(np.linspace(0.0, 2.0, 21), 12)
QUICK_PAYLOADS = np.round(np.linspace(0.0, 2.0, 5), 12)

#: The torque limit [N m] per joint: above the peak torque of Example
#: 3.4-1 (about 35 and 12 N m), below what the reference needs with the
#: heaviest payload (about 83 and 35 N m at 2 kg).
TAU_MAX = (60.0, 25.0)

#: The laws studied: the lessons' (the textbook's robust and adaptive laws
#: have lessons of their own).
LAWS = ("ct", "ct-gravity", "pd-gravity", "pid", "pd")

#: Anti-windup modes tried for laws with integral action.
ANTI_WINDUP = ("clamp", "backcalc")

#: Half-width of the Monte Carlo draws, as a fraction of the nominal value.
SPREAD = 0.2

#: The real arm's parameters the Monte Carlo draws.
DRAWN = ("m1", "m2", "a1", "a2")

DRAWS, QUICK_DRAWS = 1000, 24

#: Members per integration: a law's 1,000 draws in two chunks, one per core.
CHUNK = 500
RANDOM_SEED = 20040

#: The metrics kept in the CSV files (columns of ``tc.sweep``'s rows).
METRICS = ("max_error_last_half", "max_error", "rms_error", "peak_torque1",
           "peak_torque2", "diverged", "status", "diverged_at", "nfev")


# -- the scenarios -------------------------------------------------------------

def study_scenario(tf=TF):
    """Example 3.4-1 with the study's solver, the controller believing the nominal arm.

    The nominal arm is given as the controller's model, so that changing
    the real arm (a payload, or a Monte Carlo draw of ``m1 ... a2``) never
    changes what the controller believes.
    """
    return tc.Scenario(model=tc.ArmParams(), tf=tf,
                       samples=int(round(SAMPLES_PER_SECOND * tf)) + 1,
                       rtol=TOLERANCE, atol=TOLERANCE)


def variants(law, tau_max=TAU_MAX):
    """``[(label, scenario changes)]``: no limit, the limit, and each anti-windup mode.

    The anti-windup modes only for a law with integral action (elsewhere
    there is nothing to wind up).
    """
    limited = {"tau_max": tau_max, "rtol": LIMITED_TOLERANCE, "atol": LIMITED_TOLERANCE}
    found = [("no limit", {}), ("limit", limited)]
    if tc.get_law(law).integral_action:
        found += [(f"limit + {mode}", {**limited, "anti_windup": mode})
                  for mode in ANTI_WINDUP]
    return found


# -- 1. payload ------------------------------------------------------------------

def payload_curves(scenario, payloads=PAYLOADS, tau_max=TAU_MAX, laws=None):
    """``[(curve, batch)]``: each law and variant, and its batch over the payload."""
    found = []
    for law in (LAWS if laws is None else laws):
        for label, changes in variants(law, tau_max):
            curve = {"law": tc.get_law(law).name, "label": label,
                     "tau_max": changes.get("tau_max"),
                     "anti_windup": changes.get("anti_windup")}
            found.append((curve, (law, [{"payload": float(p)} for p in payloads],
                                  scenario.replace(**changes))))
    return found


def payload_study(scenario, payloads=PAYLOADS, tau_max=TAU_MAX, laws=None, n_jobs=-1,
                  backend=None, progress=None):
    """One batch over the payload per law and variant.

    Returns ``[{"law", "label", "tau_max", "anti_windup", "sweep"}]``, one
    entry per curve, ``sweep`` the :class:`~twolink_ctl.SweepResult` over
    ``payload`` [kg] (in the order of `payloads`).
    """
    curves = payload_curves(scenario, payloads, tau_max, laws)
    results = run_batches([batch for _, batch in curves], chunk=CHUNK, n_jobs=n_jobs,
                          backend=backend, progress=progress)
    return [{**curve, "sweep": result} for (curve, _), result in zip(curves, results)]


def payload_rows(curves):
    """The rows of ``payload.csv``: law, limit, anti-windup, payload, metrics."""
    rows = []
    for curve in curves:
        limit = curve["tau_max"] or (math.nan, math.nan)
        for row in curve["sweep"].rows:
            rows.append({"law": curve["law"], "tau_max1": float(limit[0]),
                         "tau_max2": float(limit[1]),
                         "anti_windup": curve["anti_windup"] or "none",
                         "payload": row["payload"], **{k: row[k] for k in METRICS}})
    return rows


def limit_payload(scenario, tau_max=TAU_MAX, high=10.0):
    """The smallest payload [kg] for which the reference needs more torque than `tau_max`.

    The torque the reference needs, ``M(q_d) ddq_d + V(q_d, dq_d) + G(q_d)``
    on the arm with the payload, over one cycle; it is affine in the
    payload, so its largest excess over the limit is convex in it and
    crosses zero once: bisection finds where.  0 if even the arm without
    a payload needs more; infinity if `high` kg still fits.
    """
    t = np.linspace(0.0, scenario.trajectory.horizon, 2001)
    q_d, dq_d, ddq_d = scenario.trajectory.desired(t)
    limit = np.asarray(tau_max, dtype=float)[:, None]

    def excess(payload):
        arm = dataclasses.replace(scenario.arm, payload=payload)
        return float((np.abs(tc.inverse_dynamics(q_d, dq_d, ddq_d, arm)) - limit).max())

    low = 0.0
    if excess(low) > 0:
        return 0.0
    if excess(high) <= 0:
        return math.inf
    for _ in range(60):
        middle = (low + high) / 2
        low, high = (middle, high) if excess(middle) <= 0 else (low, middle)
    return high


def static_payload_error(scenario, payload):
    """``max |M0(q_d)^-1 (G(q_d) - G0(q_d))| / Kp`` [rad]: the payload's gravity, filtered.

    What computed torque's error settles near when the controller does not
    know of `payload`, the arm moving slowly against Kp (the reference's
    acceleration, about 1 rad/s^2, against Kp = 100 1/s^2).
    """
    t = np.linspace(0.0, scenario.trajectory.horizon, 401)
    q_d = scenario.trajectory.desired(t)[0]
    model = scenario.controller_model
    heavy = dataclasses.replace(model, payload=payload)
    extra = tc.gravity_torque(q_d, heavy) - tc.gravity_torque(q_d, model)
    errors = [np.linalg.solve(tc.mass_matrix(q_d[:, k], model), extra[:, k]) / scenario.kp
              for k in range(t.size)]
    return float(np.abs(errors).max())


# -- 2. Monte Carlo --------------------------------------------------------------

def monte_carlo_points(draws, random_seed, spread=SPREAD, nominal=None):
    """`draws` real arms: ``m1, m2, a1, a2`` each uniform in ``nominal (1 +/- spread)``.

    Returns a list of ``{"m1": ..., "m2": ..., "a1": ..., "a2": ...}`` [kg,
    m], the explicit points of a ``tc.sweep``.  The same `random_seed`
    gives the same draws (``numpy.random.default_rng``).

    Examples
    --------
    >>> points = monte_carlo_points(3, 7)
    >>> points == monte_carlo_points(3, 7), sorted(points[0])
    (True, ['a1', 'a2', 'm1', 'm2'])
    """
    nominal = tc.ArmParams() if nominal is None else nominal
    factors = np.random.default_rng(random_seed).uniform(1.0 - spread, 1.0 + spread,
                                                         size=(draws, len(DRAWN)))
    return [{name: getattr(nominal, name) * float(f) for name, f in zip(DRAWN, row)}
            for row in factors]


def monte_carlo_study(scenario, points, laws=None, n_jobs=-1, backend=None, progress=None):
    """``{law: SweepResult}``: every law on every drawn arm, one batch per law."""
    laws = [tc.get_law(law) for law in (LAWS if laws is None else laws)]
    results = run_batches([(law, points, scenario) for law in laws], chunk=CHUNK,
                          n_jobs=n_jobs, backend=backend, progress=progress)
    return {law.name: result for law, result in zip(laws, results)}


def study(scenario, payloads, points, n_jobs=-1, backend=None, progress=None):
    """``(curves, {law: SweepResult})``: the payload study and the Monte Carlo,
    every batch's chunks on the same workers at once."""
    curves = payload_curves(scenario, payloads)
    laws = [tc.get_law(law) for law in LAWS]
    batches = [batch for _, batch in curves] + [(law, points, scenario) for law in laws]
    results = run_batches(batches, chunk=CHUNK, n_jobs=n_jobs, backend=backend,
                          progress=progress)
    found = [{**curve, "sweep": result} for (curve, _), result in zip(curves, results)]
    return found, {law.name: result for law, result in zip(laws, results[len(curves):])}


class ProgressLine:
    """``robustness: 1,234 of 5,250 runs`` on stderr: rewritten in place on a
    terminal, else a line at every tenth of the way."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.shown = -1

    def __call__(self, done, total):
        tenth = 10 * done // total
        if self.tty:
            end = "\n" if done == total else ""
            print(f"\rrobustness: {done:,} of {total:,} runs", end=end, file=self.stream,
                  flush=True)
        elif tenth > self.shown:
            print(f"robustness: {done:,} of {total:,} runs", file=self.stream, flush=True)
        self.shown = tenth


def monte_carlo_rows(results):
    """The rows of ``monte_carlo.csv``: draw, the arm drawn, law, metrics."""
    rows = []
    for law, result in results.items():
        for draw, row in enumerate(result.rows):
            rows.append({"draw": draw, **{name: row[name] for name in DRAWN}, "law": law,
                         **{k: row[k] for k in METRICS}})
    return rows


def spread_statistics(errors, diverged):
    """Median, 90th percentile and worst of the second-half errors, and the count diverged.

    A diverged draw counts as an infinite error (the arm was lost).  Each
    statistic is the error of an actual draw, the smallest that at least
    50 % (90 %) of the draws do not exceed (``method="inverted_cdf"``), so
    that no statistic is an interpolation with an infinity.
    """
    values = np.where(np.asarray(diverged, dtype=bool), np.inf, np.asarray(errors, float))
    median, p90 = np.quantile(values, [0.5, 0.9], method="inverted_cdf")
    return {"median": float(median), "p90": float(p90), "worst": float(values.max()),
            "diverged": int(np.count_nonzero(diverged)), "draws": int(values.size)}


# -- files -----------------------------------------------------------------------

def write_csv(rows, path):
    """Rows of dicts as CSV, atomically; floats at full precision (``repr``)."""
    def cell(value):
        if isinstance(value, (bool, np.bool_)):
            return str(bool(value))
        return repr(float(value)) if isinstance(value, (float, np.floating)) else value

    with atomic_writer(path, newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(rows[0])
        writer.writerows([cell(row[k]) for k in rows[0]] for row in rows)
    return path


# -- figures ---------------------------------------------------------------------

_VARIANT_STYLES = {"limit + clamp": {"linestyle": (0, (4, 2)), "marker": "s"},
                   "limit + backcalc": {"linestyle": (0, (1, 1.2)), "marker": "^"}}


@style.styled
def payload_figure(curves, limit_at=None):
    """The second-half error against the payload: without and with the torque limit."""
    fig, (free, limited) = style.new_figure(1, 2, size=(11.0, 5.2), sharey=True)
    lost = False
    for curve in curves:
        ax = free if curve["tau_max"] is None else limited
        sweep = curve["sweep"]
        payload = sweep.column("payload")
        error = sweep.column("max_error_last_half")
        diverged = sweep.column("diverged")
        line = {**style.law_style(curve["law"]), "marker": "o", "markersize": 3.5,
                **_VARIANT_STYLES.get(curve["label"], {})}
        # Each law's colour is its legend on the left; the right panel's
        # legend names what only it has: the anti-windup variants.
        label = (curve["law"] if curve["label"] == "no limit" else
                 "_nolegend_" if curve["label"] == "limit" else
                 f"{curve['law']}, {curve['label'][len('limit + '):]}")
        ax.plot(payload, error, label=label, **line)
        if diverged.any():
            ax.plot(payload[diverged], error[diverged], linestyle="none", marker="X",
                    markersize=11, markerfacecolor="none", markeredgecolor="black",
                    markeredgewidth=1.4, label=None if lost else "diverged (arm lost)")
            lost = True
    for ax, title in ((free, "unknown payload, no torque limit"),
                      (limited, f"unknown payload, torque limit {limit_text(curves)}")):
        style.log_axis(ax.yaxis)
        ax.set_title(title)
        ax.set_xlabel("payload at the tool, unknown to the controller [kg]")
    if limit_at is not None and math.isfinite(limit_at):
        limited.axvline(limit_at, color="0.3", linestyle=":", linewidth=1.2,
                        label="the reference needs more than the limit")
    free.set_ylabel("steady error: max |e| over the second half [rad]")
    for ax in (free, limited):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="lower right")
    return fig


def limit_text(curves):
    """``"(60, 25) N m"``: the torque limit of the limited curves."""
    limit = next(c["tau_max"] for c in curves if c["tau_max"] is not None)
    return "(" + ", ".join(f"{v:g}" for v in limit) + ") N m"


@style.styled
def monte_carlo_figure(results, spread=SPREAD):
    """Box plot of the second-half error per law over the drawn arms (log scale)."""
    fig, (ax,) = style.new_figure(size=(9.0, 5.0))
    laws = list(results)
    rng = np.random.default_rng(0)   # only the horizontal jitter of the dots
    data, labels = [], []
    for k, law in enumerate(laws):
        errors = results[law].column("max_error_last_half")
        diverged = results[law].column("diverged")
        kept = errors[~diverged]
        data.append(kept)
        labels.append(law if not diverged.any() else f"{law}\n({diverged.sum()} diverged)")
        colour = style.law_style(law)["color"]
        ax.plot(k + 1 + rng.uniform(-0.18, 0.18, kept.size), kept, linestyle="none",
                marker="o", markersize=2.5, color=colour, alpha=0.45)
    boxes = ax.boxplot(data, tick_labels=labels, whis=(0, 100), widths=0.55,
                       patch_artist=True, medianprops={"color": "black"})
    for box, law in zip(boxes["boxes"], laws):
        box.set(facecolor=style.law_style(law)["color"], alpha=0.25)
    style.log_axis(ax.yaxis)
    ax.set_ylabel("steady error: max |e| over the second half [rad]")
    draws = len(results[laws[0]])
    ax.set_title(f"{draws} arms with m1, m2, a1, a2 within ±{100 * spread:g} % of "
                 "Example 3.4-1's,\nthe controller believing the nominal arm "
                 "(box: quartiles, whiskers: extremes)")
    return fig


# -- printing and recording --------------------------------------------------------

def error_text(value, diverged=False, width=10):
    """``" 1.23e-02"``, or ``"diverged"`` for a lost run (or an infinite statistic)."""
    return f"{'diverged' if diverged or not math.isfinite(value) else f'{value:.2e}':>{width}}"


def print_payload_table(curves, shown):
    """The second-half error [rad] at the payloads `shown`, one line per curve."""
    print(f"{'law':<11} {'variant':<17}" + "".join(f"{p:>8.2g} kg" for p in shown))
    for curve in curves:
        sweep = curve["sweep"]
        payload, error = sweep.column("payload"), sweep.column("max_error_last_half")
        diverged = sweep.column("diverged")
        cells = [error_text(error[i], diverged[i], 11)
                 for i in (int(np.argmin(np.abs(payload - p))) for p in shown)]
        print(f"{curve['law']:<11} {curve['label']:<17}" + "".join(cells))


def record_payload(args, curves, scenario):
    record = _common.record
    for curve in curves:
        sweep = curve["sweep"]
        payload, error = sweep.column("payload"), sweep.column("max_error_last_half")
        diverged = sweep.column("diverged")
        name = curve["law"] + {"no limit": "_free", "limit": "_limit",
                               "limit + clamp": "_clamp",
                               "limit + backcalc": "_backcalc"}[curve["label"]]
        middle = int(np.argmin(np.abs(payload - payload[-1] / 2)))
        for suffix, at in (("0", 0), ("mid", middle), ("max", -1)):
            record(args, f"{name}_{suffix}", error[at], ".2e")
        record(args, f"{name}_diverged", int(diverged.sum()), "d")
        if diverged.any():
            first = int(np.argmax(diverged))
            record(args, f"{name}_first_diverged", payload[first], "g")
            # The same payload with each anti-windup mode: what it saves.
            for other in curves:
                if other["law"] == curve["law"] and other["anti_windup"]:
                    record(args, f"{name}_first_diverged_{other['anti_windup']}",
                           other["sweep"].column("max_error_last_half")[first], ".2e")
    payload = curves[0]["sweep"].column("payload")
    record(args, "payload_max", payload[-1], "g")
    record(args, "payload_mid", payload[int(np.argmin(np.abs(payload - payload[-1] / 2)))], "g")
    record(args, "payload_points", len(payload), "d")
    record(args, "backcalc_gain", scenario.backcalc_gain, "g")
    record(args, "chunk", CHUNK, "d")


def record_monte_carlo(args, statistics):
    for law, stats in statistics.items():
        for key in ("median", "p90", "worst"):
            _common.record(args, f"mc_{law}_{key}", stats[key], ".2e")
        _common.record(args, f"mc_{law}_diverged", stats["diverged"], "d")
    if "ct" in statistics and "pid" in statistics:
        _common.record(args, "mc_ct_over_pid", statistics["ct"]["median"]
                       / statistics["pid"]["median"], ".1f")


# -- the command -------------------------------------------------------------------

def _whole_number(text):
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def _positive_int(text):
    value = _whole_number(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _jobs(text):
    value = _whole_number(text)
    if value == 0:
        raise argparse.ArgumentTypeError("must not be 0 (1: in this process, "
                                         "N: N processes, -1: one per CPU)")
    return value


def _seed(text):
    value = _whole_number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {value}")
    return value


def options(parser):
    parser.add_argument("--draws", type=_positive_int, default=None, metavar="N",
                        help=f"Monte Carlo draws (default {DRAWS}, {QUICK_DRAWS} with --quick)")
    parser.add_argument("--random-seed", type=_seed, default=RANDOM_SEED, metavar="S",
                        help=f"random seed of the draws (default {RANDOM_SEED})")
    parser.add_argument("--jobs", type=_jobs, default=-1, metavar="N",
                        help="worker processes (default -1: one per CPU; 1: none)")
    parser.add_argument("--dask", default=None, metavar="ADDRESS",
                        help="run on the Dask cluster whose scheduler is at ADDRESS "
                             "(tcp://HOST:8786), or 'local' to start one here")
    parser.add_argument("--quick", action="store_true",
                        help=f"{len(QUICK_PAYLOADS)} payloads and {QUICK_DRAWS} draws: "
                             "a check in seconds, not a study")


@contextlib.contextmanager
def dask_backend(address, jobs):
    """``"dask"`` with a client connected to `address` (``"local"``: a new cluster), else None."""
    if address is None:
        yield None
        return
    import distributed

    cluster = None
    try:
        if address == "local":
            cluster = distributed.LocalCluster(n_workers=jobs if jobs > 0 else None,
                                               processes=True, threads_per_worker=1)
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as err:
        if cluster is not None:
            cluster.close()
        raise SystemExit(f"robustness: cannot reach the Dask scheduler at {address}: "
                         f"{str(err).splitlines()[0] if str(err) else type(err).__name__}")
    try:
        print(f"Dask: {len(client.scheduler_info()['workers'])} workers at "
              f"{client.scheduler.address}")
        yield "dask"
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _workers(args):
    """How many processes the batches' chunks ran on (Dask: its own count)."""
    if args.jobs > 0:
        return args.jobs
    return max(1, (os.cpu_count() or 1) + 1 + args.jobs)


def run(args):
    scenario = study_scenario(args.tf)
    payloads = QUICK_PAYLOADS if args.quick else PAYLOADS
    draws = args.draws or (QUICK_DRAWS if args.quick else DRAWS)
    record = _common.record
    points = monte_carlo_points(draws, args.random_seed)
    started = time.perf_counter()
    with dask_backend(args.dask, args.jobs) as backend:
        curves, results = study(scenario, payloads, points, n_jobs=args.jobs,
                                backend=backend, progress=ProgressLine())
    elapsed = time.perf_counter() - started
    runs = sum(len(curve["sweep"]) for curve in curves) + sum(map(len, results.values()))

    print(f"runs of {args.tf:g} s, {scenario.samples} samples, in batches: "
          f"{BATCH_METHODS[scenario.method]} at rtol = atol = "
          f"{record(args, 'tolerance', TOLERANCE, 'g')} per run ("
          f"{record(args, 'limited_tolerance', LIMITED_TOLERANCE, 'g')} under the torque "
          f"limit); steady error = "
          f"max |e| over t >= {record(args, 'half', args.tf / 2, 'g')} s")
    record(args, "tf", args.tf, "g")
    where = "the Dask cluster" if args.dask else \
        f"{record(args, 'workers', _workers(args), 'd')} worker process(es)"
    print(f"{record(args, 'runs', runs, ',d')} runs in "
          f"{record(args, 'seconds', elapsed, '.0f')} s on {where}")
    print(f"\n1. payload at the tool, unknown to the controller, 0 to "
          f"{payloads[-1]:g} kg ({len(payloads)} points); torque limit tau_max = "
          f"({record(args, 'tau_max1', TAU_MAX[0], 'g')}, "
          f"{record(args, 'tau_max2', TAU_MAX[1], 'g')}) N m")
    at = limit_payload(scenario)
    print(f"   the reference needs more torque than the limit from a payload of "
          f"{record(args, 'limit_payload', at, '.2f')} kg")
    estimate = static_payload_error(scenario, payloads[-1])
    print(f"   computed torque's static estimate max |M0^-1 (G - G0)| / Kp at "
          f"{payloads[-1]:g} kg: {record(args, 'static_estimate', estimate, '.3f')} rad")
    print("   steady error [rad]:")
    print_payload_table(curves, QUICK_PAYLOADS)
    record_payload(args, curves, scenario)
    write_csv(payload_rows(curves), args.out / "payload.csv")
    args.written.append("payload.csv")

    spread = record(args, "spread", 100 * SPREAD, "g")
    print(f"\n2. Monte Carlo: {record(args, 'draws', draws, 'd')} arms, m1, m2, a1, a2 "
          f"each uniform within +/-{spread} % of Example 3.4-1's, random seed "
          f"{record(args, 'random_seed', args.random_seed, 'd')}; the controller "
          "believes the nominal arm")
    statistics = {law: spread_statistics(r.column("max_error_last_half"),
                                         r.column("diverged")) for law, r in results.items()}
    print(f"   {'law':<11}{'median':>10}{'90th pct':>10}{'worst':>10}   diverged  [rad]")
    for law, stats in statistics.items():
        print(f"   {law:<11}{error_text(stats['median'])}{error_text(stats['p90'])}"
              f"{error_text(stats['worst'])}   {stats['diverged']:>3d} of {stats['draws']}")
    record_monte_carlo(args, statistics)
    write_csv(monte_carlo_rows(results), args.out / "monte_carlo.csv")
    args.written.append("monte_carlo.csv")

    from twolink_ctl import plotting
    with plotting.pyplot_figures() if args.show else contextlib.nullcontext():
        _common.save(payload_figure(curves, limit_at=at), args, "payload")
        _common.save(monte_carlo_figure(results), args, "monte_carlo")
    return curves, results


def main():
    args = _common.arguments(__doc__, "robustness", tf=TF, extra=options)
    try:
        run(args)
    except tc.ParameterError as err:       # say, a --tf beyond what a scenario takes
        print(f"robustness: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    except tc.SimulationError as err:
        raise SystemExit(f"robustness: {err}") from None
    except KeyboardInterrupt:
        print("robustness: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    finally:
        if args.dask is None and args.jobs != 1:
            from twolink_ctl.sweeps import stop_workers
            stop_workers()      # no worker process outlives the lesson
    _common.finish(args)


if __name__ == "__main__":
    main()
