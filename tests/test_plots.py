"""The figures of a run, checked by structure: axes, titles, units, data.

Pixels are not compared.  What is compared is what a reader relies on:
each curve carries exactly the simulated samples, the desired signal is
the dashed one, the joints differ by more than colour, every axis names
its unit, and nothing is drawn outside the page.
"""

import numpy as np
import pytest

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import twolink_ctl as tc  # noqa: E402
from twolink_ctl import plotting as plots  # noqa: E402

TF, SAMPLES = 2.0, 201


@pytest.fixture(scope="module")
def pid():
    return tc.simulate("pid", tf=TF, samples=SAMPLES)


@pytest.fixture(scope="module")
def ct_run():
    return tc.simulate("ct", tf=TF, samples=SAMPLES)


@pytest.fixture(scope="module")
def diverged():
    # Ki far above Kp*Kv = 2000: the arm spins up within 0.2 s.
    result = tc.simulate("pid", ki=1e6, tf=TF, samples=SAMPLES)
    assert result.diverged
    return result


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def _line(ax, label):
    found = [line for line in ax.get_lines() if line.get_label() == label]
    assert len(found) == 1, f"no single line labelled {label!r} in {ax.get_title()!r}"
    return found[0]


def _titles(fig):
    texts = [ax.get_title() for ax in fig.axes]
    if fig._suptitle is not None:
        texts.append(fig._suptitle.get_text())
    return " ".join(texts)


def _tool_xy(q):
    # Independent of twolink_ctl.dynamics: a1 = a2 = 1 m.
    return (np.cos(q[0]) + np.cos(q[0] + q[1]), np.sin(q[0]) + np.sin(q[0] + q[1]))


# -- every figure ----------------------------------------------------------------

@pytest.mark.parametrize("name", list(plots.FIGURES))
def test_every_figure_names_the_law_and_labels_its_axes_with_units(pid, name):
    fig = plots.FIGURES[name](pid)
    assert "law pid (PID + gravity)" in _titles(fig)
    for ax in fig.axes:
        labels = [ax.get_xlabel(), ax.get_ylabel()]
        if ax.name == "3d":
            labels.append(ax.get_zlabel())
        for label in labels:
            if label:  # a shared x axis labels only the bottom panel
                assert "[" in label and "]" in label, f"no unit in {label!r}"
        assert ax.get_xlabel() or ax.get_ylabel()
    assert fig.legends or any(ax.get_legend() is not None for ax in fig.axes)


@pytest.fixture(scope="module")
def longest_title():
    # "computed torque without Coriolis" is the longest law title.
    return tc.simulate("ct-gravity", tf=TF, samples=SAMPLES)


@pytest.mark.parametrize("name", list(plots.FIGURES))
def test_nothing_is_drawn_outside_the_page(longest_title, name):
    """Titles, labels and legends lie inside the figure (none is clipped)."""
    fig = plots.FIGURES[name](longest_title)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    texts = [fig._suptitle] if fig._suptitle is not None else []
    for ax in fig.axes:
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label]
        if ax.name == "3d":
            texts.append(ax.zaxis.label)
        if ax.get_legend() is not None:
            texts.append(ax.get_legend())
    for artist in texts:
        if not artist.get_visible() or (hasattr(artist, "get_text") and not artist.get_text()):
            continue
        box = artist.get_window_extent(renderer)
        assert box.x0 >= page.x0 - 1 and box.x1 <= page.x1 + 1, artist
        assert box.y0 >= page.y0 - 1 and box.y1 <= page.y1 + 1, artist


@pytest.mark.parametrize("name", list(plots.FIGURES))
def test_a_diverged_run_says_so_in_the_title(diverged, name):
    fig = plots.FIGURES[name](diverged)
    assert f"diverged at t = {diverged.diverged_at:.3g} s" in _titles(fig)
    # The time axis ends where the run stopped, not at tf.
    for ax in fig.axes:
        if ax.get_xlabel().startswith("time"):
            assert ax.get_xlim()[1] == pytest.approx(diverged.diverged_at)


# -- the original's figures, one by one -----------------------------------------

def test_angles_real_solid_with_markers_desired_dashed_on_top(pid):
    fig = plots.angles_figure(pid)
    (ax,) = fig.axes
    q1, q2 = _line(ax, "$q_1$"), _line(ax, "$q_2$")
    np.testing.assert_array_equal(q1.get_xdata(), pid.t)
    np.testing.assert_array_equal(q1.get_ydata(), pid.q[0])
    np.testing.assert_array_equal(q2.get_ydata(), pid.q[1])
    desired = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert len(desired) == 2
    np.testing.assert_array_equal(desired[0].get_ydata(), pid.q_desired[0])
    np.testing.assert_array_equal(desired[1].get_ydata(), pid.q_desired[1])
    # The desired reference is independent of the run: A sin(pi t), A cos(pi t).
    np.testing.assert_allclose(desired[0].get_ydata(), 0.1 * np.sin(np.pi * pid.t), atol=1e-15)
    np.testing.assert_allclose(desired[1].get_ydata(), 0.1 * np.cos(np.pi * pid.t), atol=1e-15)
    assert all(line.zorder > q1.zorder for line in desired)
    # Not colour alone: the joints carry different markers.
    assert q1.get_linestyle() == q2.get_linestyle() == "-"
    assert q1.get_marker() != q2.get_marker()
    assert ax.get_xlim() == (0.0, TF)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == ["$q_1$", "$q_2$", "desired $q_d$"]


def test_velocities_one_panel_per_joint_with_the_desired_rate(pid):
    fig = plots.velocities_figure(pid)
    assert len(fig.axes) == 2
    for joint, ax in enumerate(fig.axes):
        n = joint + 1
        real = _line(ax, rf"$\dot q_{n}$")
        desired = _line(ax, rf"desired $\dot q_{{d{n}}}$")
        np.testing.assert_array_equal(real.get_ydata(), pid.dq[joint])
        np.testing.assert_array_equal(desired.get_ydata(), pid.dq_desired[joint])
        assert desired.get_linestyle() == "--"
        assert "[rad/s]" in ax.get_ylabel()
    assert fig.axes[1].get_xlabel() == "time $t$ [s]"


def test_phase_planes_plot_rate_against_angle_and_one_desired_cycle(pid):
    fig = plots.phase_figure(pid)
    assert [ax.get_title() for ax in fig.axes] == ["joint 1", "joint 2"]
    cycle = pid.t <= 2.0 * pid.scenario.trajectory.period
    for joint, ax in enumerate(fig.axes):
        n = joint + 1
        real = _line(ax, rf"real $(q_{n}, \dot q_{n})$")
        np.testing.assert_array_equal(real.get_xdata(), pid.q[joint])
        np.testing.assert_array_equal(real.get_ydata(), pid.dq[joint])
        desired = _line(ax, "desired")
        np.testing.assert_array_equal(desired.get_xdata(), pid.q_desired[joint, cycle])
        start = _line(ax, "start $x_0$")
        assert (start.get_xdata()[0], start.get_ydata()[0]) == \
            (pid.scenario.x0[joint], pid.scenario.x0[joint + 2])
        assert ax.get_xlabel() == f"$q_{n}$ [rad]"


def test_desired_tool_path_uses_the_originals_x_time_y_axes(pid):
    fig = plots.tool_desired_figure(pid)
    (ax,) = fig.axes
    assert ax.name == "3d"
    assert "x" in ax.get_xlabel() and "[m]" in ax.get_xlabel()
    assert ax.get_ylabel() == "time $t$ [s]"
    assert "y" in ax.get_zlabel() and "[m]" in ax.get_zlabel()
    (line,) = ax.get_lines()
    x, t, y = line.get_data_3d()
    x_d, y_d = _tool_xy(pid.q_desired)
    np.testing.assert_allclose(x, x_d, atol=1e-14)
    np.testing.assert_array_equal(t, pid.t)
    np.testing.assert_allclose(y, y_d, atol=1e-14)


def test_real_tool_path_against_the_desired_one(pid):
    fig = plots.tool_path_figure(pid)
    (ax,) = fig.axes
    real, desired = _line(ax, "real tool path"), _line(ax, "desired")
    x, t, y = real.get_data_3d()
    np.testing.assert_allclose(np.vstack([x, y]), np.vstack(_tool_xy(pid.q)), atol=1e-14)
    np.testing.assert_array_equal(t, pid.t)
    assert desired.get_linestyle() == "--" and real.get_linestyle() == "-"


def test_torques_and_the_inverse_dynamics_reference(pid):
    fig = plots.torques_figure(pid)
    (ax,) = fig.axes
    np.testing.assert_array_equal(_line(ax, r"$\tau_1$").get_ydata(), pid.tau[0])
    np.testing.assert_array_equal(_line(ax, r"$\tau_2$").get_ydata(), pid.tau[1])
    assert ax.get_ylabel() == r"joint torque $\tau$ [N m]"
    assert ax.get_xlabel() == "time $t$ [s]"   # the original had these two swapped


def test_nominal_torque_is_the_inverse_dynamics_of_the_reference(pid):
    nominal = plots.nominal_torque(pid)
    q_d, dq_d, ddq_d = pid.scenario.trajectory.desired(pid.t)
    for k in (0, 57, 200):
        np.testing.assert_allclose(
            nominal[:, k], tc.inverse_dynamics(q_d[:, k], dq_d[:, k], ddq_d[:, k],
                                               pid.scenario.arm), rtol=1e-13)


def test_exact_computed_torque_converges_onto_the_nominal_torque(ct_run):
    """Once e has decayed (e ~ t exp(-10 t)), law ct applies tau(q_d) itself."""
    late = ct_run.t > 1.5
    gap = np.abs(ct_run.tau - plots.nominal_torque(ct_run))[:, late]
    assert gap.max() < 1e-3
    assert np.abs(ct_run.tau - plots.nominal_torque(ct_run))[:, 0].max() > 1.0


def test_errors_linear_and_log(pid):
    (ax,) = plots.errors_figure(pid).axes
    np.testing.assert_array_equal(_line(ax, "$e_1 = q_{d1} - q_1$").get_ydata(), pid.e[0])
    np.testing.assert_array_equal(_line(ax, "$e_2 = q_{d2} - q_2$").get_ydata(), pid.e[1])
    np.testing.assert_array_equal(pid.e, pid.q_desired - pid.q)
    assert ax.get_yscale() == "linear"
    (ax,) = plots.errors_figure(pid, log=True).axes
    assert ax.get_yscale() == "log"
    np.testing.assert_array_equal(_line(ax, "$|e_1|$").get_ydata(), np.abs(pid.e[0]))


def test_summary_page_has_four_panels_and_the_headline_numbers(pid):
    fig = plots.summary_figure(pid)
    assert len(fig.axes) == 4
    title = fig._suptitle.get_text()
    assert pid.law.formula in title
    assert f"{pid.metrics()['max_error_last_half']:.3g} rad" in title
    errors = fig.axes[1]
    assert errors.get_yscale() == "log"
    np.testing.assert_allclose(_line(errors, r"$\|e\|$").get_ydata(),
                               np.sqrt(pid.e[0] ** 2 + pid.e[1] ** 2), rtol=1e-15)
    path = fig.axes[3]
    np.testing.assert_allclose(_line(path, "real").get_xdata(), _tool_xy(pid.q)[0], atol=1e-14)


def test_comparison_puts_every_law_on_shared_axes(pid, ct_run, diverged):
    results = [ct_run, pid, diverged]
    for log in (False, True):
        fig = plots.comparison_errors_figure(results, log=log)
        assert len(fig.axes) == 2
        assert fig.axes[0].get_shared_y_axes().joined(fig.axes[0], fig.axes[1])
        assert fig.axes[0].get_yscale() == ("log" if log else "linear")
        for joint, ax in enumerate(fig.axes):
            lines = [line for line in ax.get_lines() if not line.get_label().startswith("_")]
            assert len(lines) == 3
            expect = np.abs(pid.e[joint]) if log else pid.e[joint]
            np.testing.assert_array_equal(np.asarray(lines[1].get_ydata()), expect)
            styles = {(line.get_color(), str(line.get_linestyle())) for line in lines[:2]}
            assert len(styles) == 2
        labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
        assert labels[0] == "ct: computed torque"
        assert f"diverged at t = {diverged.diverged_at:.3g} s" in labels[2]
        plt.close(fig)


# -- saving ---------------------------------------------------------------------

@pytest.mark.parametrize("fmt,magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_save_figure_writes_the_format_asked_for(pid, tmp_path, fmt, magic):
    fig = plots.errors_figure(pid)
    path = plots.save_figure(fig, tmp_path / f"e.{fmt}", format=fmt)
    assert path.read_bytes().startswith(magic)
    assert [p.name for p in tmp_path.iterdir()] == [f"e.{fmt}"]   # no temporary left


def test_a_failed_save_keeps_the_old_file(pid, tmp_path, monkeypatch):
    path = tmp_path / "e.png"
    path.write_bytes(b"old figure")
    fig = plots.errors_figure(pid)

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(fig, "savefig", broken)
    with pytest.raises(OSError):
        plots.save_figure(fig, path)
    assert path.read_bytes() == b"old figure"
    assert [p.name for p in tmp_path.iterdir()] == ["e.png"]
