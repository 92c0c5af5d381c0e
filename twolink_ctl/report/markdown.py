r"""The Markdown report of one law's analysis (``LAW_analysis.md``).

Each paragraph is chosen by what holds for the law analysed, never by its
name: whether it scales its gains by the inertia (then its rest poles are
the textbook polynomial's), whether its frozen-time poles move along the
reference, whether its loop at rest is the textbook loop, whether its gain
margins are finite, lower or upper, whether it has integral action and
whether Routh-Hurwitz applies to it.  Every number comes from the analysis
and is formatted by :mod:`twolink_ctl.report.text`.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.ki_limit import KI_LIMIT_METHOD
from ..analysis.poles import damping_ratios
from ..signals import JOINTS
from .text import (disk_margin_text, format_matrix, format_number, format_poles,
                   format_relative_difference, gains_text,
                   gain_margin_range_text, margin_range_table, margin_table, pole_groups,
                   pole_text, table)

__all__ = ["markdown_report", "FIGURE_CAPTIONS"]

#: Caption of each figure of :mod:`twolink_ctl.plotting.analysis`, by name.
FIGURE_CAPTIONS = {
    "poles": "Closed-loop poles at every frozen time (colour: time) and at rest (circles).",
    "bode": "Bode plot of each joint's loop at the rest point, margins marked.",
    "nyquist": "Nyquist plot of each joint's loop at the rest point.",
    "margins": "Loop margins at each frozen time along the reference.",
    "ki_sweep": "Worst real part of the poles against Ki, with the Routh-Hurwitz limit.",
}

# Relative spread below which a margin "moves only slightly" along the reference.
_SLIGHT = 0.1


def _polynomial_text(coefficients, names=None):
    """``s^2 + 20 s + 100`` from coefficients (leading 1), or with gain names."""
    degree = len(coefficients) - 1
    terms = [f"s^{degree}"]
    for power, value in zip(range(degree - 1, -1, -1), coefficients[1:]):
        shown = names[degree - 1 - power] if names else format_number(value)
        terms.append(f"{shown}" + ("" if power == 0 else " s" if power == 1 else f" s^{power}"))
    return " + ".join(terms)


def _gain_units(analysis):
    """The gains' units where the rest dynamics say how the law applies them.

    Through the inertia (``D = Kv M``): 1/s^2, 1/s, 1/s^3.  Directly as
    torques (``D = Kv I``): N m/rad, N m s/rad, N m/(rad s).
    """
    dynamics = analysis.rest_dynamics
    if dynamics is None:
        return {}
    if analysis.textbook_polynomial() is not None:
        return {"kp": "1/s^2", "kv": "1/s", "ki": "1/s^3"}
    s = analysis.scenario
    if np.allclose(dynamics.damping, s.kv * np.eye(JOINTS), rtol=1e-6, atol=1e-6 * s.kv):
        return {"kp": "N m/rad", "kv": "N m s/rad", "ki": "N m/(rad s)"}
    return {}


def _header(analysis):
    law, s = analysis.law, analysis.scenario
    model = "exact (the controller's model is the arm)" if analysis.exact_model \
        else f"mismatched: {s.model.to_dict()}"
    return [
        f"# Linearised analysis of law `{law.name}` ({law.title})",
        "",
        f"**Verdict: {analysis.verdict}.** {analysis.verdict_details}",
        "",
        table(["", ""], [
            ["law", f"`{law.formula}`" if law.formula else law.name],
            ["gains", gains_text(law, s, _gain_units(analysis))],
            ["arm", ", ".join(f"{k} = {format_number(v)}" for k, v in s.arm.to_dict().items())],
            ["controller model", model],
            ["reference", s.trajectory.description],
        ]),
    ]


# -- at rest ----------------------------------------------------------------------

def _rest_reading(analysis):
    """What the rest poles are, read off the law's damping and stiffness."""
    dynamics = analysis.rest_dynamics
    textbook = analysis.textbook_polynomial()
    integral = dynamics.integral_stiffness is not None
    if textbook is not None:
        coefficients, names = textbook
        scaled = "D = Kv M(q*), K = Kp M(q*)" + (", K_I = Ki M(q*)" if integral else "")
        polynomial = _polynomial_text(coefficients)
        roots = np.roots(coefficients)
        agreement, nearest = analysis.textbook_agreement()
        text = [
            f"The law scales its damping and stiffness by the arm's inertia ({scaled}), so "
            f"each joint's error has the characteristic polynomial "
            f"`{_polynomial_text(coefficients, names)}` = `{polynomial}`, roots "
            f"{format_poles(roots, 6)}, at every rest configuration. The linearised "
            f"diagram's characteristic polynomial matches `({polynomial})^2` to "
            f"{format_number(agreement, 2)} relative in its coefficients, its poles match "
            f"the roots to {format_number(nearest, 2)}."]
        if nearest > 1e3 * agreement:
            text.append(
                "(A repeated root is numerically sensitive: a perturbation d of the "
                "matrix moves a double pole by about sqrt(d), so the poles agree less "
                "closely than the polynomial.)")
        return text
    matrices = (f"D = {format_matrix(dynamics.damping)} N m s/rad and K = "
                f"{format_matrix(dynamics.stiffness)} N m/rad")
    if integral:
        matrices += f", K_I = {format_matrix(dynamics.integral_stiffness)} N m/(rad s)"
    equation = "M(q*) d''' + D d'' + K d' + K_I d = 0" if integral else \
        "M(q*) d'' + D d' + K d = 0"
    text = [f"At rest the linearised loop is `{equation}` for a small displacement d, "
            f"with M(q*) = {format_matrix(dynamics.inertia)} kg m^2 and {matrices}."]
    reading = dynamics.per_unit_inertia()
    if reading is not None:
        own = _polynomial_text([1.0] + [v for v in reading if v is not None])
        text.append("D and K are multiples of the inertia, but not with the scenario's "
                    f"gains: each joint obeys `{own}`, whatever the configuration.")
    else:
        determinant = "M(q*) s^3 + D s^2 + K s + K_I" if integral else "M(q*) s^2 + D s + K"
        text.append(f"D and K are not multiples of the inertia, so the poles are the roots "
                    f"of `det({determinant})` and move with the configuration through M(q*).")
    if not analysis.exact_model:
        text.append("The controller's model differs from the arm, so what the law "
                    "cancels is its model's inertia and gravity, not the arm's.")
    return text


def _rest_section(analysis):
    rest = analysis.rest
    rows = []
    for p, count in pole_groups(rest.poles[0]):
        shown = f"{count} pair" + ("s" if count > 1 else "") if p.imag else str(count)
        rows.append([pole_text(p, 6), shown, format_number(damping_ratios([p])[0]),
                     format_number(abs(p))])
    return "\n".join([
        "## Closed-loop poles at rest",
        "",
        f"Linearised at {rest.points[0].label}, zero velocity, constant reference: "
        f"**{rest.verdict}**; worst real part {format_number(rest.max_real_part, 6)} 1/s, "
        f"smallest damping ratio {format_number(rest.min_damping)}.",
        "",
        table(["pole [1/s]", "multiplicity", "damping ratio", "natural frequency [rad/s]"],
              rows),
        "",
        " ".join(_rest_reading(analysis)),
    ])


# -- along the reference -----------------------------------------------------------------

def _span(trajectory):
    periodic = trajectory.cycle_time is not None
    end = "<" if periodic else "<="
    return (f"{'one cycle' if periodic else 'the move'} of the reference "
            f"(0 <= t {end} {format_number(trajectory.horizon)} s)")


def _angle(value):
    """An angle of the reference [rad]; round-off of sin(pi) shown as 0."""
    return format_number(0.0 if abs(value) < 1e-12 else value)


def _every(step):
    if step == 1:
        return "Every time"
    ordinal = {2: "2nd", 3: "3rd"}.get(step, f"{step}th")
    return f"Every {ordinal} time"


def _trajectory_section(analysis, rows_wanted=10):
    along = analysis.trajectory
    times = along.times
    worst = along.worst_index
    step = max(1, len(times) // rows_wanted)
    picks = sorted(set(range(0, len(times), step)) | {worst})
    rows = []
    for k in picks:
        point = along.points[k]
        rows.append([format_number(point.t) + (" (worst)" if k == worst else ""),
                     ", ".join(_angle(v) for v in point.q_d),
                     format_number(along.max_real_parts[k]),
                     format_number(along.min_dampings[k]), format_poles(along.poles[k])])
    feedforward = "" if analysis.law.feeds_forward else (
        " This law has no acceleration feed-forward, so the arm does not "
        "follow the reference exactly: the linearisation is taken at the desired "
        "state, which the real motion only approaches.")
    if along.moves:
        low = format_number(along.max_real_parts.min())
        motion = (f"The poles move along the reference: the worst real part runs from "
                  f"{low} to {format_number(along.max_real_part)} 1/s.")
    else:
        motion = ("The poles are the same at every frozen time: this law's linearised "
                  "error dynamics do not depend on where the reference is.")
    damping_at = along.points[int(np.argmin(along.min_dampings))].t
    return "\n".join([
        "## Frozen-time poles along the reference",
        "",
        f"{len(times)} times over {_span(analysis.scenario.trajectory)}, linearised at "
        "the desired state q = q_d(t), dq = dq_d(t), eps = 0, with the reference as an "
        f"input held at its value at t.{feedforward} {motion}",
        "",
        table(["", "value"], [
            ["worst (largest) real part [1/s]",
             f"{format_number(along.max_real_part, 6)} at t = "
             f"{format_number(along.points[worst].t)} s"],
            ["smallest damping ratio",
             f"{format_number(along.min_damping)} at t = {format_number(damping_at)} s"],
            ["all poles in the left half-plane", "yes" if along.stable else "**no**"],
        ]),
        "",
        f"{_every(step)} (the full list is in the JSON file):",
        "",
        table(["t [s]", "q_d [rad]", "worst real part [1/s]", "smallest damping",
               "poles [1/s]"], rows),
    ])


# -- margins --------------------------------------------------------------------------

def _textbook_loop_text(analysis):
    """Each joint's loop at rest when it is the textbook loop, in numbers."""
    s = analysis.scenario
    if analysis.law.integral_action:
        return (
            f"Here each joint's loop is (Kv s^2 + Kp s + Ki) / s^3. Its phase crosses "
            f"-180 deg at w = sqrt(Ki/Kv) = {format_number(math.sqrt(s.ki / s.kv))} rad/s, "
            f"where |L| = Kp Kv / Ki: the gain margin Ki / (Kp Kv) = "
            f"{format_number(s.ki / (s.kp * s.kv))} is a *lower* gain margin. The loop is "
            "conditionally stable: the gain can be raised without limit, but scaling "
            "it by k < Ki/(Kp Kv) makes it unstable, since s^3 + k Kv s^2 + k Kp s + "
            "k Ki is stable iff k Kp Kv > Ki. That is the condition Ki < Kp Kv read "
            "as a margin (python-control reports the crossing nearest to gain 1, "
            "which here is this lower margin).")
    w = math.sqrt((s.kv**2 + math.sqrt(s.kv**4 + 4 * s.kp**2)) / 2)
    return (
        f"Here each joint's loop is (Kv s + Kp) / s^2: its phase, "
        f"atan(Kv w / Kp) - 180 deg, never reaches -180 deg at a finite "
        f"frequency, so the gain margin is infinite. |L(jw)| = 1 at "
        f"w^2 = (Kv^2 + sqrt(Kv^4 + 4 Kp^2)) / 2, w = {format_number(w)} rad/s, "
        f"phase margin atan(Kv w / Kp) = "
        f"{format_number(math.degrees(math.atan(s.kv * w / s.kp)))} deg.")


def _gain_margin_meaning(joints):
    """What the gain margins of these joints mean, from their kinds."""
    kinds = {m.gain_margin_kind for m in joints}
    said = []
    if kinds == {""}:
        said.append("Neither joint's Nyquist plot crosses the negative real axis: the "
                    "gain margin is infinite.")
    if "lower" in kinds:
        said.append("A gain margin below 1 is a *lower* gain margin: the loop is "
                    "conditionally stable, and scaling its gain down by that factor "
                    "makes it unstable (python-control reports the crossing nearest "
                    "to gain 1).")
    if "upper" in kinds:
        said.append("A gain margin above 1 is the factor by which the loop gain may "
                    "grow before the loop goes unstable.")
    return " ".join(said)


def _margins_section(analysis):
    m = analysis.margins
    flat = " (arm horizontal: gravity's stiffness dG/dq is zero)" \
        if np.allclose(m.point.q, 0.0) else ""
    if analysis.rest_loop_is_textbook():
        meaning = _textbook_loop_text(analysis)
    else:
        meaning = ("Here the joints' loops are not the textbook loop of computed torque "
                   "(the law does not cancel the arm's inertia and gravity at this "
                   "point, or couples the joints): the margins above are this law's own. "
                   + _gain_margin_meaning(m.joints))
    text = [
        "## Loop margins at the plant input (rest point)",
        "",
        f"The loop is broken at the joint torques and linearised at {m.point.label}"
        f"{flat}. L = -d tau_cmd / d tau (python-control's negative-feedback convention); "
        "each joint's margins are taken with the other joint's loop closed "
        "(`control.stability_margins`).",
        "",
        margin_table(m, "markdown"),
        "",
        disk_margin_text(m),
        "",
        meaning,
    ]
    for extra in analysis.margins_at:
        text += ["", f"At {extra.point.label}:", "", margin_table(extra, "markdown"), "",
                 disk_margin_text(extra)]
    return "\n".join(text)


def _spread(low, high):
    return abs(high - low) / max(abs(high), abs(low), 1e-300)


def _along_margins_text(analysis):
    """Why (and how far) the margins move along the reference, for this law."""
    along, poles = analysis.margins_along_trajectory, analysis.trajectory
    phase, disk = along.overall_range("phase_margin_deg"), along.overall_range("disk_margin")
    gains = np.concatenate([along.values(j, "gain_margin") for j in range(JOINTS)])
    if max(_spread(*phase), _spread(*disk)) < 1e-6 and np.ptp(gains) == 0:
        return "The margins are the same at every frozen time."
    if poles.moves:
        opening = "The closed-loop poles move along the reference, and so do the margins. "
    else:
        opening = ("The closed-loop poles are the same at every frozen time, yet the "
                   "margins move: the closed loop's error dynamics do not change along the "
                   "reference, but the loop broken at the torque does. ")
    physics = (
        "A loop broken at the torque sees the arm *without* the controller: linearised "
        "at rest at q it is L(s) = (D s + K_c) (M s^2 + K)^-1, with K = dG/dq gravity's "
        "stiffness and D, K_c the controller's damping and stiffness (moving points add "
        "velocity terms). K = 0 with the arm horizontal, q = (0, 0). Where K has a "
        "negative eigenvalue (near the horizontal: unless both links point below it) "
        "the arm with its torque held fixed falls away from the point: M s^2 + K has a "
        "real pole in the right half-plane, L(0) can be real and negative (a phase "
        "crossover at 0 rad/s), and the loop then has a *lower* gain margin: scale the "
        "loop gain down by that factor and the controller no longer holds the arm up. "
        "Where K is positive definite the arm with fixed torque swings about the point "
        "like a pendulum and the gain margin can be infinite.")
    finite = np.isfinite(gains)
    low, high = along.extremes("gain_margin")
    if finite.any() and not finite.all():
        case = (f"Along this reference the gain margin switches between such cases, "
                f"{gain_margin_range_text(low, high)}.")
    elif finite.all():
        case = f"Along this reference the gain margin stays finite, " \
               f"{gain_margin_range_text(low, high)}."
    else:
        case = "Along this reference the gain margin stays infinite."
    phases = [along.range(j, "phase_margin_deg") for j in range(JOINTS)]
    if max(_spread(*p) for p in phases + [disk]) < _SLIGHT:
        rest = ("The phase margins and the disk margin, set near the crossover "
                "frequency, move only slightly.")
    else:
        rest = "The phase margins and the disk margin move too."
    return opening + physics + " " + case + " " + rest


def _along_margins_section(analysis):
    along = analysis.margins_along_trajectory
    low, high = along.overall_range("disk_margin")
    return "\n".join([
        "## Loop margins along the reference",
        "",
        f"The same, at the {len(along.margins)} frozen times (desired state, "
        "torque at the controller's value there), from the smallest to the largest:",
        "",
        margin_range_table(along, "markdown"),
        "",
        f"MIMO disk margin alpha from {format_number(low)} to {format_number(high)}.",
        "",
        _along_margins_text(analysis),
    ])


# -- the integral gain ------------------------------------------------------------------

def _ki_section(analysis):
    s = analysis.scenario
    rh, lin = analysis.ki_limit_routh_hurwitz, analysis.ki_limit_linearized
    textbook = analysis.textbook_polynomial() is not None
    if not math.isfinite(rh):
        rh_row = ["Routh-Hurwitz on one cubic per joint",
                  "does not apply: the rest dynamics are not one cubic per joint", ""]
        limit, name = lin, "the linearised limit"
    else:
        method = "s^3 + Kv s^2 + Kp s + Ki" if textbook else "s^3 + d s^2 + k s + c Ki"
        rh_row = [f"Routh-Hurwitz on {method}",
                  f"{'Kp Kv' if textbook else 'd k / c'} = {format_number(rh)}", ""]
        limit, name = rh, "the Routh-Hurwitz limit"
    difference = format_relative_difference((lin - rh) / rh) if math.isfinite(rh) else ""
    rows = [rh_row, [f"linearised diagram at rest, {KI_LIMIT_METHOD} on the worst real part",
                     format_number(lin, 10), difference]]
    for check in analysis.simulation_checks:
        rows.append([f"simulation, Ki = {format_number(check.factor)} x limit = "
                     f"{format_number(check.ki)}, {format_number(check.tf)} s", check.verdict,
                     f"error growth x{format_number(check.growth, 3)}"])
    title = "Ki < Kp Kv" if textbook else "on Ki"
    text = [
        f"## The stability condition {title}, three ways",
        "",
        table(["method", "Ki limit [1/s^3] / result", "relative difference"], rows),
        "",
        f"Ki = {format_number(s.ki)} is {format_number(100 * s.ki / limit, 3)} % of {name}.",
    ]
    if not analysis.simulation_checks:
        text.append("(No simulation check was run; `--simulation-check` runs one.)")
    else:
        text.append("Error growth is max |e| over the last quarter of the run over "
                    "max |e| over its first quarter.")
    return "\n".join(text)


def _limits_of_the_method(analysis):
    along = analysis.trajectory
    constant = "" if along.moves else \
        " For this law A(t) does not change along the reference at all."
    return f"""\
## What this analysis shows, and what it does not

At rest the linearisation is a true linear model of small motions: poles in
the open left half-plane prove that the rest point is locally exponentially
stable (Lyapunov's indirect method), a pole in the right half-plane proves it
unstable. Along the moving reference the linearised error dynamics are
time-varying, de/dt = A(t) e. Checking that each frozen A(t_k) is stable is a
heuristic, not a proof: a time-varying system can be unstable although every
frozen A(t) is stable, and {along.times.size} samples say nothing about the
instants between them. It is trustworthy when A(t) changes slowly compared
with the decay rates.{constant} The margins are those of the linearised loop:
they bound small, linear, time-invariant gain and phase changes, not large
errors or model mismatch. The simulation is the check."""


def markdown_report(analysis, explain=True, figures=()):
    """The Markdown text of :meth:`~twolink_ctl.analysis.LawAnalysis.to_markdown`.

    Parameters
    ----------
    analysis : LawAnalysis
    explain : bool
        Include the paragraph on what frozen-time analysis proves.
    figures : sequence of str
        File names of the figures, shown at the end with a caption.
    """
    law = analysis.law
    parts = _header(analysis) + [
        "", _rest_section(analysis),
        "", _trajectory_section(analysis),
        "", _margins_section(analysis),
        "", _along_margins_section(analysis),
        "",
        _ki_section(analysis) if law.integral_action else
        "This law has no integral action: it does not use Ki, and there is no Ki limit.",
    ]
    if explain:
        parts += ["", _limits_of_the_method(analysis)]
    if figures:
        parts += ["", "## Figures"]
        for name in figures:
            kind = str(name).rsplit(".", 1)[0].removeprefix(f"{law.name}_")
            caption = FIGURE_CAPTIONS.get(kind, kind)
            parts += ["", f"![{caption}]({name})", "", f"*{caption}*"]
    return "\n".join(parts) + "\n"
