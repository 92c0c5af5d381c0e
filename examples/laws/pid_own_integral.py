"""A law with a memory: PID whose integral is a state of the law itself.

The built-in ``pid`` reads ``eps`` from a separate ``integrator`` block.
This law keeps the integral of the error as a state of its own instead::

    d eps/dt = e,   tau = M(q) (Kv de + Kp e + Ki eps) + G(q)

It is the same closed loop, built another way: its runs agree with the
built-in ``pid`` to the solver's accuracy.

Run it:  python -m twolink_ctl.simulate --law examples/laws/pid_own_integral.py:pid_own_integral
"""

import twolink_ctl as tc


def derivative(signals, state, model, gains):
    """``d eps/dt = e`` [rad]: the integral of the tracking error."""
    return {"eps": signals["e"]}


def torque(signals, model, gains, state):
    """PID through the inertia matrix, with gravity compensation [N m]."""
    a = gains.kv * signals["de"] + gains.kp * signals["e"] + gains.ki * state["eps"]
    return tc.mass_matrix(signals["q"], model) @ a + tc.gravity_torque(signals["q"], model)


pid_own_integral = tc.Law(
    "pid-own-integral", torque, reads=("q", "e", "de"),
    title="PID + gravity, integral as the law's state",
    formula="tau = M(q)(Kv de + Kp e + Ki eps) + G(q), d eps/dt = e",
    states={"eps": 2}, derivative=derivative)
