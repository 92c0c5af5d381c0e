"""Laws as plug-ins: a law registered here, in the test, runs everywhere a built-in does."""

import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import twolink_ctl as tc
from conftest import LAW_NAMES
from reference import LAW_NUMBER, desired, reference_run, terms


def half_coriolis(signals, model, gains):
    """tau = M(q)(ddq_d + Kv de + Kp e) + 0.5 V(q, dq) + G(q): a term no built-in law has."""
    q, dq = signals["q"], signals["dq"]
    a = signals["ddq_d"] + gains.kv * signals["de"] + gains.kp * signals["e"]
    return (tc.mass_matrix(q, model) @ a + 0.5 * tc.coriolis_vector(q, dq, model)
            + tc.gravity_torque(q, model))


HALF_CORIOLIS = tc.Law("half-coriolis", half_coriolis, ("q", "dq", "ddq_d", "e", "de"),
                       formula="tau = M(q)(ddq_d + Kv de + Kp e) + 0.5 V(q,dq) + G(q)")


def flat_half_coriolis(t, x, kp=100.0, kv=20.0, m=(1.0, 1.0, 1.0, 1.0, 9.8)):
    """The same closed loop written out by hand from SPEC.md's equations."""
    qd, qdp, qdpp = desired(t)
    e = (qd[0] - x[0], qd[1] - x[1])
    ep = (qdp[0] - x[2], qdp[1] - x[3])
    m11, m12, m22, v1, v2, g1, g2 = terms(m, x)
    s1 = qdpp[0] + kv * ep[0] + kp * e[0]
    s2 = qdpp[1] + kv * ep[1] + kp * e[1]
    f1 = m11 * s1 + m12 * s2 + 0.5 * v1 + g1
    f2 = m12 * s1 + m22 * s2 + 0.5 * v2 + g2
    r1, r2 = f1 - v1 - g1, f2 - v2 - g2
    det = m11 * m22 - m12 * m12
    return [x[2], x[3], (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det]


@pytest.fixture
def registered():
    law = tc.register_law(HALF_CORIOLIS)
    yield law
    del tc.LAWS[law.name]


def test_a_registered_law_matches_an_independent_flat_integration(registered):
    r = tc.simulate("half-coriolis", tf=4.0, samples=401)
    sol = solve_ivp(flat_half_coriolis, (0, 4.0), [0.1, 0.0, 0.0, 0.0], method="DOP853",
                    t_eval=r.t, rtol=1e-13, atol=1e-13)
    assert np.abs(r.q - sol.y[:2]).max() < 1e-9
    assert np.abs(r.dq - sol.y[2:]).max() < 1e-8
    # Half the Coriolis torque is left uncancelled: the error is small but not
    # the closed form's (which falls below 1e-13 rad by t = 4 s).
    assert 1e-9 < r.metrics()["max_error_last_half"] < 1e-3


def test_a_law_object_needs_no_registration():
    r = tc.simulate(HALF_CORIOLIS, tf=1.0, samples=11)
    assert r.law is HALF_CORIOLIS and r.status == "ok"
    assert tc.closed_loop(HALF_CORIOLIS).name == "closed_loop[half-coriolis]"


def test_a_law_from_a_file(tmp_path):
    path = tmp_path / "my_law.py"
    path.write_text(textwrap.dedent('''
        import twolink_ctl as tc

        def torque(signals, model, gains):
            return gains.kp * signals["e"] + gains.kv * signals["de"] \\
                + tc.gravity_torque(signals["q"], model)

        law = tc.Law("file-pd", torque, ("q", "e", "de"))
    '''))
    law = tc.get_law(f"{path}:law")
    assert law.name == "file-pd"
    mine = tc.simulate(law, tf=2.0, samples=201)
    builtin = tc.simulate("pd", tf=2.0, samples=201)
    np.testing.assert_allclose(mine.q, builtin.q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("spec,message", [
    ("missing.py:law", "law file not found"),
    ("{dir}/broken.py:law", "cannot load the law file: ZeroDivisionError"),
    ("{dir}/other.py:law", "has no Law named 'law' .it defines other."),
    ("{dir}/other.py:1x", "after the ':' comes the name"),
])
def test_bad_law_files_are_one_line_errors(tmp_path, spec, message):
    (tmp_path / "broken.py").write_text("1 / 0\n")
    (tmp_path / "other.py").write_text(
        "import twolink_ctl as tc\nother = tc.LAWS['pd']\n")
    with pytest.raises(tc.ParameterError, match=message) as err:
        tc.get_law(spec.format(dir=tmp_path))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("kwargs,message", [
    ({"reads": ("q", "ddq")}, "cannot read signal 'ddq'.*did you mean .*'ddq_d'"),
    ({"reads": ("q", "e", "eps")}, "reads 'eps' exactly when it has integral_action"),
    ({"reads": ("q", "e"), "integral_action": True}, "reads 'eps' exactly when"),
    ({"torque": 3}, "torque must be a function"),
    ({"name": ""}, "plain name"),
    ({"name": "/abs/dir/ESCAPED"}, "plain name"),
    ({"name": "bad\nname"}, "plain name"),
    ({"name": "../../x"}, "plain name"),
    ({"name": "a/b"}, "plain name"),
    ({"name": ".hidden"}, "plain name"),
])
def test_malformed_laws_are_rejected(kwargs, message):
    fields = {"name": "x", "torque": half_coriolis, "reads": ("q",)} | kwargs
    with pytest.raises(tc.ParameterError, match=message):
        tc.Law(**fields)


def test_registering_a_taken_name_or_number_says_so():
    with pytest.raises(tc.ParameterError, match="already registered"):
        tc.register_law(tc.Law("pid", half_coriolis, ("q",)))
    with pytest.raises(tc.ParameterError, match="number 2 is taken by 'ct-gravity'"):
        tc.register_law(tc.Law("x", half_coriolis, ("q",), number=2))


def test_a_torque_of_the_wrong_shape_is_named():
    law = tc.Law("bad", lambda s, m, g: np.zeros(3), ("q",))
    with pytest.raises(tc.ParameterError, match="must return 2 numbers, got shape .3,."):
        tc.controller_system(law).output(0.0, [], np.zeros(2))


@pytest.mark.parametrize("law", [name for name in LAW_NAMES if name in LAW_NUMBER])
def test_every_built_in_law_matches_the_independent_reference(law):
    t = np.linspace(0, 3, 301)
    r = tc.simulate(law, tf=3.0, samples=301)
    ref = reference_run(law, t)
    assert np.abs(r.q - ref["q"]).max() < 1e-9
    np.testing.assert_allclose(r.tau, ref["tau"], rtol=0, atol=1e-6)


def test_pd_gains_act_as_torques():
    """pd: tau = Kp e + Kv de + G(q); at rest on the reference the torque is G."""
    law = tc.get_law("pd")
    q = np.array([0.3, -0.2])
    zero = np.zeros(2)
    tau = law.torque({"q": q, "e": np.array([0.01, 0.0]), "de": zero}, tc.ArmParams(),
                     tc.Gains(kp=50.0, kv=5.0))
    np.testing.assert_allclose(tau, tc.gravity_torque(q, tc.ArmParams()) + [0.5, 0.0])
    assert law.gain_names == ("kp", "kv") and law.number is None
