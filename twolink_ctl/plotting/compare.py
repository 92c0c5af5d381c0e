"""Several runs on shared axes, each labelled and styled by what makes it different.

:func:`comparison_errors_figure` draws the tracking errors of any list of
runs: the four laws on one scenario (the command line's
``comparison_errors``), or the same law with other gains, masses or
trajectories.  :func:`run_labels` and :func:`run_styles` decide what each
curve is called and how it looks:

- a law that appears once is called by its name and title and keeps its
  own style (:func:`~.style.law_style`);
- a law that appears more than once is told apart by the parameters that
  differ between the runs (``"pd-gravity: ..., Kp = 400, Kv = 40"``), and
  its repeats get styles of their own, so no two curves look alike;
- what every run shares and Example 3.4-1 does not goes into the title.

Examples
--------
>>> import twolink_ctl as tc
>>> from twolink_ctl.plotting import compare
>>> runs = [tc.simulate("pd-gravity", tf=1.0, samples=101),
...         tc.simulate("pd-gravity", tf=1.0, samples=101, kp=400, kv=40)]
>>> for label in compare.run_labels(runs):
...     print(label)
pd-gravity: PD + gravity, no feed-forward, Kp = 100, Kv = 20
pd-gravity: PD + gravity, no feed-forward, Kp = 400, Kv = 40
"""

from __future__ import annotations

import numpy as np

from .style import (TIME_LABEL, describe_changes, distinct_styles, end_time,
                    legend_outside, log_axis, new_figure, relevant_changes,
                    sparse_ticks, styled, wrap_list)

__all__ = ["comparison_errors_figure", "run_labels", "run_styles", "shared_changes",
           "parameters", "differing_keys"]

_MISSING = object()


def _flat(data, prefix=""):
    flat = {}
    for key, value in data.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def parameters(result):
    """The parameters of a run that matter for its law: ``{model-file key: value}``.

    Every key of the scenario's model-file table (with ``[model]`` always
    present: the arm the controller believes), without the solver settings
    (``simulation.*``) and the gains the law does not use.
    """
    table = _flat(result.scenario.to_dict(complete=True))
    gains = getattr(result.law, "gain_names", ("kp", "kv", "ki"))
    return {key: value for key, value in table.items()
            if not key.startswith("simulation.")
            and not (key.startswith("gains.") and key.partition(".")[2] not in gains)}


def differing_keys(results):
    """The keys whose value is not the same in every run that has them.

    A controller-model key that differs only because the real arm does
    (every run's model equals its arm there) is left out: the arm's key
    says it.
    """
    tables = [parameters(r) for r in results]
    keys = []
    for table in tables:
        keys += [k for k in table if k not in keys]
    differing = []
    for key in keys:
        values = {repr(t[key]) for t in tables if key in t}
        if len(values) < 2:
            continue
        section, _, name = key.partition(".")
        if section == "model" and all(t.get(key) == t.get(f"arm.{name}") for t in tables):
            continue
        differing.append(key)
    return differing


def shared_changes(results):
    """What every run has that differs from Example 3.4-1: ``{key: value}``.

    >>> import twolink_ctl as tc
    >>> runs = [tc.simulate(law, tf=0.5, samples=11, m2=1.5) for law in ("ct", "pid")]
    >>> shared_changes(runs)
    {'arm.m2': 1.5}
    """
    results = list(results)
    if not results:
        return {}
    per_run = [relevant_changes(r.scenario, r.law) for r in results]
    first = per_run[0]
    return {k: v for k, v in first.items()
            if all(repr(c.get(k, _MISSING)) == repr(v) for c in per_run[1:])}


def run_labels(results):
    """The legend label of each run: its law, and what sets it apart.

    ``"NAME: TITLE"``, followed by the parameters (that the law uses) whose
    value differs between the runs of the figure: between the runs of the
    same law where the law appears more than once, between all the runs
    otherwise.
    """
    results = list(results)
    names = [r.law.name for r in results]
    overall = differing_keys(results)
    labels = []
    for result in results:
        group = [r for r, name in zip(results, names) if name == result.law.name]
        shown = differing_keys(group) if len(group) > 1 else overall
        table = parameters(result)
        text = describe_changes({key: table[key] for key in shown if key in table})
        labels.append(f"{result.law.name}: {result.law.title}" + (f", {text}" if text else ""))
    return labels


def run_styles(results):
    """A colour and dash pattern per run, no two alike (:func:`~.style.distinct_styles`)."""
    return distinct_styles([r.law for r in results])


def _wants_log(results):
    """Log scale by default when the errors span more than two decades.

    Compared with the largest error of any run, the smallest steady error
    (largest over the second half) of any run.
    """
    largest, steady = 0.0, np.inf
    for r in results:
        if not len(r.t):
            continue
        magnitude = np.abs(r.e)
        largest = max(largest, float(magnitude.max()))
        steady = min(steady, float(magnitude[:, r.t >= r.t[-1] / 2].max()))
    return largest > 0 and largest > 100.0 * steady


@styled
def comparison_errors_figure(results, log=None, labels=None):
    """The runs' tracking errors on shared axes, one panel per joint.

    Parameters
    ----------
    results : iterable of SimulationResult
        Typically the laws on one scenario, or one law on several.
    log : bool or None
        Plot ``|e|`` on a logarithmic axis (``True``), ``e`` on a linear
        one (``False``), or (``None``, default) logarithmic when the errors
        span more than two decades, as exact computed torque's do.
    labels : sequence of str, optional
        One legend label per run, instead of :func:`run_labels`.  A run
        that diverged still says so after the label.
    """
    results = list(results)
    labels = run_labels(results) if labels is None else [str(label) for label in labels]
    if len(labels) != len(results):
        raise ValueError(f"labels: {len(labels)} given for {len(results)} runs")
    log = _wants_log(results) if log is None else bool(log)
    styles = run_styles(results)
    fig, axes = new_figure(2, 1, size=(8.0, 7.0), sharex=True, sharey=True)
    long_labels = max((len(label) for label in labels), default=0) > 42
    for joint, ax in enumerate(axes):
        n = joint + 1
        for result, label, style in zip(results, labels, styles):
            if result.diverged:
                label += f", diverged at t = {result.diverged_at:.3g} s"
            signal = np.ma.masked_equal(np.abs(result.e[joint]), 0.0) if log \
                else result.e[joint]
            ax.plot(result.t, signal, label=label, **style)
        if log:
            log_axis(ax.yaxis)
        else:
            ax.axhline(0.0, color="black", linewidth=0.8, zorder=1)
            sparse_ticks(ax.yaxis, 6)
        ax.set_ylabel(f"$|e_{n}|$ [rad]" if log else f"$e_{n} = q_{{d{n}}} - q_{n}$ [rad]")
        ax.set_title(f"joint {n}")
        ax.set_xlim(0.0, max((end_time(r) for r in results), default=1.0))
    axes[-1].set_xlabel(TIME_LABEL)
    legend_outside(axes[-1], "below", ncols=1 if long_labels else 2)
    scale = "log scale" if log else "linear scale"
    title = f"Tracking error by run ({scale})" if len({r.law.name for r in results}) < \
        len(results) else f"Tracking error by control law ({scale})"
    common = describe_changes(shared_changes(results))
    if common:
        title += "\n" + "\n".join(wrap_list(f"every run, not Example 3.4-1: {common}"))
    fig.suptitle(title)
    return fig
