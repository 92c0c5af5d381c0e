"""Trajectories as plug-ins: the protocol, the three built-in kinds, a kind of one's own."""

from dataclasses import dataclass

import numpy as np
import pytest

import twolink_ctl as tc

ARM = tc.ArmParams()


def complex_step(f, t, h=1e-30):
    """df/dt by the complex step: exact to rounding for an analytic f."""
    return np.imag(f(t + 1j * h)) / h


@pytest.mark.parametrize("elbow", ["up", "down"])
def test_circle_forward_kinematics_is_the_circle(elbow):
    circle = tc.Circle(center=(1.0, 0.5), radius=0.3, period=3.0, elbow=elbow)
    t = np.linspace(0, 6, 601)
    q_d = circle.desired(t)[0]
    x, y = tc.tool_position(q_d, ARM)
    w = 2 * np.pi / 3.0
    np.testing.assert_allclose(x, 1.0 + 0.3 * np.cos(w * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(y, 0.5 + 0.3 * np.sin(w * t), rtol=0, atol=1e-12)
    assert np.all(np.sign(q_d[1]) == (-1 if elbow == "up" else 1))


def test_circle_rates_are_the_derivatives_of_its_angles():
    """dq_d, ddq_d from the Jacobian agree with differentiating q_d itself."""
    circle = tc.Circle(center=(0.8, -0.6), radius=0.4, period=2.5, elbow="down")
    t = np.linspace(0.05, 2.4, 60)
    q_d, dq_d, ddq_d = circle.desired(t)
    h = 1e-3  # sixth-order central differences: error ~ h^6 |q^(7)|
    coefficients = np.array([-1, 9, -45, 0, 45, -9, 1]) / 60

    def derivative(f):
        return sum(c * f(t + k * h) for c, k in zip(coefficients, range(-3, 4))) / h

    np.testing.assert_allclose(derivative(lambda s: circle.desired(s)[0]), dq_d,
                               rtol=0, atol=1e-7)
    np.testing.assert_allclose(derivative(lambda s: circle.desired(s)[1]), ddq_d,
                               rtol=0, atol=1e-7)


def test_circle_tool_velocity_is_the_circle_speed():
    circle = tc.Circle(center=(1.2, 0.3), radius=0.2, period=4.0)
    for t in np.linspace(0, 4, 9):
        q_d, dq_d, _ = circle.desired(t)
        speed = np.linalg.norm(tc.tool_jacobian(q_d, ARM) @ dq_d)
        assert abs(speed - 0.2 * 2 * np.pi / 4.0) < 1e-12


@pytest.mark.parametrize("center,radius,message", [
    ((1.5, 0.0), 0.6, r"beyond the arm's reach a1 \+ a2 = 2 m"),
    ((0.1, 0.0), 0.1, r"within 0 m of the base"),
])
def test_unreachable_circles_are_clear_errors(center, radius, message):
    with pytest.raises(tc.ParameterError, match=message):
        tc.Circle(center=center, radius=radius, period=1.0)


def test_a_circle_in_a_scenario_is_bound_to_the_real_arm():
    arm = tc.ArmParams(a1=0.8, a2=0.6)
    s = tc.Scenario(arm=arm, trajectory=tc.Circle(center=(0.9, 0.2), radius=0.15))
    q_d = s.trajectory.desired(0.0)[0]
    np.testing.assert_allclose(tc.tool_position(q_d, arm), [1.05, 0.2], atol=1e-12)
    with pytest.raises(tc.ParameterError, match="reach a1 \\+ a2 = 1.4 m"):
        tc.Scenario(arm=arm, trajectory=tc.Circle(center=(1.2, 0.3), radius=0.2))


def test_computed_torque_tracks_the_circle_with_the_closed_form_error():
    """Exact cancellation: each joint's error obeys e'' + Kv e' + Kp e = 0 on any reference."""
    circle = tc.Circle(center=(1.1, 0.4), radius=0.25, period=2.0)
    q_d0, dq_d0, _ = circle.desired(0.0)
    x0 = (q_d0[0] + 0.05, q_d0[1] - 0.02, 0.0, 0.0)
    r = tc.simulate("ct", trajectory=circle, x0=x0, tf=3.0, samples=301)
    e0, de0 = q_d0 - x0[:2], dq_d0
    t = r.t
    closed = (e0[:, None] + (de0[:, None] + 10 * e0[:, None]) * t) * np.exp(-10 * t)
    assert np.abs(r.e - closed).max() < 1e-9
    # The tool really runs round the circle once the error has died out.
    x, y = r.tool[:, t > 2]
    assert np.abs(np.hypot(x - 1.1, y - 0.4) - 0.25).max() < 1e-8


def test_quintic_starts_and_ends_at_rest_and_holds():
    move = tc.Quintic(start=(0.2, -0.1), end=(1.0, 0.6), duration=1.5)
    for t in (0.0, 1.5, 4.0):
        q_d, dq_d, ddq_d = move.desired(t)
        np.testing.assert_allclose(dq_d, 0.0, atol=1e-15)
        np.testing.assert_allclose(ddq_d, 0.0, atol=1e-12)
    np.testing.assert_allclose(move.desired(0.0)[0], [0.2, -0.1])
    np.testing.assert_allclose(move.desired(1.5)[0], [1.0, 0.6])
    np.testing.assert_allclose(move.desired(4.0)[0], [1.0, 0.6])
    # Halfway the quintic is at the middle, at its top speed 15/8 span/T.
    q_half, dq_half, _ = move.desired(0.75)
    np.testing.assert_allclose(q_half, [0.6, 0.25])
    np.testing.assert_allclose(dq_half, np.array([0.8, 0.7]) * 15 / 8 / 1.5)
    assert move.cycle_time is None and move.horizon == 1.5


def test_quintic_rates_are_derivatives():
    move = tc.Quintic(start=(0.0, 0.0), end=(1.0, -2.0), duration=2.0)
    t = np.linspace(0.1, 1.9, 19)

    def q(s):  # the same polynomial, evaluated for complex s
        u = s / 2.0
        return np.outer([1.0, -2.0], u**3 * (10 - 15 * u + 6 * u**2))

    np.testing.assert_allclose(complex_step(q, t), move.desired(t)[1], rtol=1e-12)


def test_trajectories_are_chosen_in_model_files(tmp_path):
    text = tc.Scenario().to_toml().replace(
        'kind = "sinusoid"\namplitude = [0.1, 0.1]\nperiod = 1.0',
        'kind = "quintic"\nstart = [0.1, 0.1]\nend = [0.5, -0.3]\nduration = 2.0')
    path = tmp_path / "move.toml"
    path.write_text(text)
    s = tc.Scenario.from_toml(path)
    assert s.trajectory == tc.Quintic((0.1, 0.1), (0.5, -0.3), 2.0)
    assert tc.Scenario.from_toml(path).to_toml() == text
    path.write_text(text.replace('kind = "quintic"', 'kind = "quintc"'))
    with pytest.raises(tc.ParameterError, match=r"line \d+: unknown trajectory kind "
                       r"'quintc' \(did you mean 'quintic'\?\)"):
        tc.Scenario.from_toml(path)
    path.write_text(text.replace("duration = 2.0", "period = 2.0"))
    with pytest.raises(tc.ParameterError, match="unknown key trajectory.period"):
        tc.Scenario.from_toml(path)


@dataclass(frozen=True)
class Hold:
    """A trajectory of one's own: hold one pose."""

    kind = "hold-test"
    pose: tuple = (0.3, 0.2)
    cycle_time = None
    horizon = 1.0

    def __post_init__(self):
        object.__setattr__(self, "pose", tuple(self.pose))

    @property
    def description(self):
        return f"hold {self.pose}"

    def desired(self, t):
        t = np.asarray(t, dtype=float)
        zero = np.zeros((2,) + t.shape)
        return np.array(self.pose).reshape((2,) + (1,) * t.ndim) + zero, zero, zero

    def to_dict(self):
        return {"kind": self.kind, "pose": list(self.pose)}


def test_a_trajectory_of_ones_own_runs_and_reads_from_files(tmp_path):
    tc.register_trajectory(Hold)
    try:
        r = tc.simulate("pd", trajectory=Hold(), tf=5.0, samples=51)
        assert r.metrics()["final_error"] < 1e-3  # PD + gravity: rest at the pose
        s = tc.Scenario(trajectory=Hold((0.1, -0.1)))
        path = tmp_path / "hold.toml"
        path.write_text(s.to_toml())
        assert tc.Scenario.from_toml(path).trajectory == Hold((0.1, -0.1))
    finally:
        del tc.TRAJECTORIES["hold-test"]


def test_the_trajectory_block_reads_its_trajectory_from_params():
    block = tc.trajectory_system()
    move = tc.Quintic()
    got = block.output(0.7, [], [], params={"trajectory": move})
    np.testing.assert_allclose(got, np.concatenate(move.desired(0.7)))


def test_the_sinusoid_on_floats_is_its_desired_to_the_last_bit(rng):
    for trajectory in (tc.Sinusoid(), tc.Sinusoid(amplitude=(0.7, -0.3), period=0.37)):
        for t in [0.0, 1.0, 2.5, 9.999, *rng.uniform(0, 100, 20)]:
            entries = trajectory.desired_entries(float(t))
            assert all(type(v) is float for v in entries)
            assert entries == tuple(np.concatenate(trajectory.desired(float(t))).tolist())


def test_built_in_laws_give_floats_for_floats_and_arrays_for_arrays(rng):
    model = tc.ArmParams(m2=1.3)
    for law in tc.LAWS.values():
        # A law's own parameters at their defaults, its own states at random.
        gains = tc.Gains(ki=50.0, params=tuple((name, param.default)
                                               for name, param in law.params.items()))
        pairs = {name: tuple(rng.uniform(-1, 1, 2).tolist()) for name in law.reads}
        state = {name: tuple(rng.uniform(0.5, 1.5, size).tolist())
                 for name, size in law.states.items()}
        extra = (state,) if state else ()
        arrays = ({k: np.array(v) for k, v in state.items()},) if state else ()
        on_floats = law.torque(pairs, model, gains, *extra)
        on_arrays = law.torque({k: np.array(v) for k, v in pairs.items()}, model, gains,
                               *arrays)
        assert isinstance(on_floats, tuple) and isinstance(on_arrays, np.ndarray)
        assert on_floats == tuple(on_arrays.tolist())


@dataclass(frozen=True)
class _DoubledSinusoid(tc.Sinusoid):
    """Changes desired (twice the reference), not desired_entries."""

    kind = "doubled-sinusoid-test"

    def desired(self, t):
        return tuple(2.0 * signal for signal in super().desired(t))


def test_a_subclass_that_changes_desired_is_simulated_with_its_own_reference():
    trajectory = _DoubledSinusoid()
    entries = tc.trajectories.reference_entries(trajectory)
    assert list(entries(0.3)) == np.concatenate(trajectory.desired(0.3)).tolist()
    # The controller tracks the reference of the right-hand side, the error
    # is taken against the outputs': with the parent's reference in the
    # one, the error would be of the reference's size (0.1 rad).
    run = tc.simulate("ct", tc.Scenario(trajectory=trajectory), tf=2.0, samples=21)
    assert np.abs(run.e[:, -1]).max() < 1e-6


def test_the_sinusoid_has_one_public_name():
    """``Sinusoid``, like ``Quintic`` and ``Circle``; the pages and lessons use it."""
    from pathlib import Path

    from twolink_ctl import trajectories

    assert "Sinusoid" in trajectories.__all__
    assert "SinusoidTrajectory" not in trajectories.__all__
    root = Path(__file__).resolve().parent.parent
    for path in [*root.joinpath("docs").rglob("*.md"), *root.joinpath("examples").glob("*.py"),
                 root / "README.md"]:
        if "generated" not in path.parts:
            assert "SinusoidTrajectory" not in path.read_text(encoding="utf-8"), path
