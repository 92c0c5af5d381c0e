"""A law with a memory: PD whose rate is a filtered derivative of the angle.

Real joints often have encoders but no tachometers: the rate is not
measured.  This law reads no ``dq``.  It keeps a state ``z`` of its own, a
first-order lag of the measured angle with time constant ``T_f``, and takes
the joint rate as the filter's derivative::

    dz/dt = w,   w = (q - z) / T_f      (w -> dq as T_f -> 0)

    tau = M(q) (ddq_d + Kv (dq_d - w) + Kp e) + V(q, w) + G(q)

The filter starts at the measured angle, ``z(0) = q(0)``, so that ``w(0) =
0``.  ``T_f`` is a parameter of the law: set it as ``--param T_f=0.005``,
``tc.simulate(law, T_f=0.005)``, ``[gains] T_f = 0.005`` in a model file,
or sweep it (``python -m twolink_ctl.sweep --law FILE:pd_filtered --param
T_f=0.001:0.02:5``).

Run it:  python -m twolink_ctl.simulate --law examples/laws/pd_filtered.py:pd_filtered
"""

# --8<-- [start:law]
import twolink_ctl as tc


def initial(signals, model, gains):
    """The filter starts at the measured angle: no rate at t = 0."""
    return {"z": signals["q"]}


def filtered_rate(signals, state, gains):
    """``w = (q - z) / T_f`` [rad/s], the rate the law believes in."""
    return (signals["q"] - state["z"]) / gains.T_f


def derivative(signals, state, model, gains):
    """``dz/dt = w``: the filter's state follows the angle."""
    return {"z": filtered_rate(signals, state, gains)}


def torque(signals, model, gains, state):
    """Computed torque on the filtered rate [N m]."""
    q, w = signals["q"], filtered_rate(signals, state, gains)
    a = signals["ddq_d"] + gains.kv * (signals["dq_d"] - w) + gains.kp * signals["e"]
    return tc.inverse_dynamics(q, w, a, model)


pd_filtered = tc.Law(
    "pd-filtered", torque, reads=("q", "e", "dq_d", "ddq_d"),
    title="computed torque, filtered rate",
    formula="tau = M(q)(ddq_d + Kv (dq_d - w) + Kp e) + V(q, w) + G(q), w = (q - z)/T_f",
    params={"T_f": tc.Param(0.005, unit="s", low=1e-5, high=1.0, symbol="T_f",
                            help="time constant of the rate filter")},
    states={"z": 2}, initial=initial, derivative=derivative)
# --8<-- [end:law]
