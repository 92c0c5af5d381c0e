"""Model files: any document gives a valid Scenario or a ParameterError, nothing else."""

import json
import math

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import twolink_ctl as tc
from twolink_ctl.scenario import _SCHEMA

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

SETTINGS = settings(max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

KEYS = sorted({key for keys in _SCHEMA.values() for key in keys})
NAMES = st.sampled_from(KEYS) | st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,8}", fullmatch=True)

scalars = (st.floats(allow_nan=True, allow_infinity=True)
           | st.integers(min_value=-10**6, max_value=10**6)
           | st.booleans()
           | st.text(st.characters(exclude_categories=("Cs",)), max_size=8)
           | st.sampled_from(["DOP853", "RK23", "Radau", "rk45"]))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4), max_leaves=6)

pair = st.lists(st.floats(-1, 1), min_size=2, max_size=2)
plausible = {
    "arm": {k: st.floats(0.1, 5) for k in ("m1", "m2", "a1", "a2", "g")},
    "trajectory": {"amplitude": pair, "period": st.floats(0.1, 3)},
    "gains": {"kp": st.floats(1, 500), "kv": st.floats(1, 50), "ki": st.floats(0, 500)},
    "initial_state": {"q": pair, "dq": pair},
    "simulation": {"tf": st.floats(0.01, 20), "samples": st.integers(2, 5000),
                   "method": st.sampled_from(["DOP853", "RK45", "LSODA"]),
                   "rtol": st.floats(1e-12, 1e-3), "atol": st.floats(1e-12, 1e-3)},
}
near_misses = (st.sampled_from([0, 0.0, -1.0, -1e-300, 1, 2.5, "1.0", "", [], [1.0],
                                [1.0, 2.0, 3.0], ["a", "b"], True, "rk45", "euler"])
               | st.floats(-1e6, 0))
plausible["model"] = plausible["arm"]


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON's escapes are valid TOML basic strings
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


def toml_document(doc):
    lines = []
    for section, table in doc.items():
        lines.append(f"[{section}]")
        lines += [f"{key} = {toml_value(value)}" for key, value in table.items()]
    return "\n".join(lines) + "\n"


def chance(percent):
    """True `percent` % of the time (sampled, so not biased to an end)."""
    return st.sampled_from([False] * (100 - percent) + [True] * percent)


@st.composite
def documents(draw):
    """Mostly near-valid documents with a few keys mutated, dropped or added."""
    doc = {}
    for section, keys in plausible.items():
        if section == "model" and draw(chance(50)):
            continue
        if draw(chance(3)):
            continue  # a missing section
        table = {}
        for key, strategy in keys.items():
            if draw(chance(3)):
                continue  # a missing key
            kind = draw(st.sampled_from(["valid"] * 92 + ["junk"] * 3 + ["near miss"] * 5))
            table[key] = draw({"valid": strategy, "junk": values, "near miss": near_misses}[kind])
        if draw(chance(5)):
            table.setdefault(draw(NAMES), draw(values))
        name = draw(NAMES) if draw(chance(3)) else section
        doc.setdefault(name, table)
    return doc


def check(path):
    try:
        scenario = tc.Scenario.from_toml(path)
    except tc.ParameterError as err:
        assert str(path) in str(err)
        assert "\n" not in str(err).strip() or "TOML" in str(err)
        return None
    assert isinstance(scenario, tc.Scenario)
    assert scenario.arm.m1 > 0 and scenario.samples >= 2 and scenario.tf > 0
    return scenario


@SETTINGS
@given(documents())
def test_generated_model_files(tmp_path, doc):
    path = tmp_path / "fuzz.toml"
    text = toml_document(doc)
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        assume(False)  # the generator wrote invalid TOML; not what is tested here
    path.write_text(text)
    check(path)


@SETTINGS
@given(st.text(max_size=200) | st.binary(max_size=100).map(lambda b: b.decode("latin-1")))
def test_arbitrary_text(tmp_path, text):
    path = tmp_path / "junk.toml"
    path.write_bytes(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text)
    check(path)


def test_non_utf8_file(tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes(b"[arm]\nm1 = \xff\n")
    with pytest.raises(tc.ParameterError, match="cannot read"):
        tc.Scenario.from_toml(path)
