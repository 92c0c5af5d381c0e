"""The diagram picture is read from the model's own connection matrices."""

import re
import shutil

import control as ct
import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl.graph import Wire, connections, diagram_dot, render_dot

from conftest import LAW_NAMES

needs_dot = pytest.mark.skipif(shutil.which("dot") is None,
                               reason="Graphviz 'dot' is not installed")


def block_edges(system):
    return {(w.source, w.signal, w.destination) for w in connections(system)
            if w.destination != "output" and w.source != "input"}


def test_pid_wiring_is_the_textbook_diagram():
    # The PID loop of SPEC.md, wire by wire: reference and plant feed the two
    # error junctions, the error feeds the integrator, everything the law
    # reads (q, e, de, eps; not dq) feeds the controller, and the torque drives the arm.
    expected = {
        ("trajectory", "q_d", "tracking_error"), ("arm", "q", "tracking_error"),
        ("trajectory", "dq_d", "rate_error"), ("arm", "dq", "rate_error"),
        ("tracking_error", "e", "integrator"),
        ("arm", "q", "controller"),
        ("tracking_error", "e", "controller"), ("rate_error", "de", "controller"),
        ("integrator", "eps", "controller"),
        ("controller", "tau", "arm"),
    }
    assert block_edges(tc.closed_loop("pid")) == expected


@pytest.mark.parametrize("law", LAW_NAMES)
def test_every_wire_joins_signals_of_the_same_name(law):
    # closed_loop wires by name; a wire whose two ends had different names
    # would mean the picture is not reading the real connection map.
    system = tc.closed_loop(law)
    wires = connections(system, group_channels=False)
    assert wires and all(w.signal == w.destination_signal for w in wires)
    # One wire per nonzero entry of the three maps, no more, no fewer.
    assert len(wires) == sum(int(np.count_nonzero(m)) for m in
                             (system.connect_map, system.input_map, system.output_map))


def test_feedforward_wire_only_where_the_law_feeds_ddq_d_forward():
    assert ("trajectory", "ddq_d", "controller") in block_edges(tc.closed_loop("ct"))
    assert ("trajectory", "ddq_d", "controller") not in block_edges(tc.closed_loop("pd-gravity"))


def test_channels_are_grouped_and_can_be_listed():
    system = tc.closed_loop("ct")
    grouped = connections(system)
    single = connections(system, group_channels=False)
    assert len(single) == 2 * len(grouped)
    assert Wire("controller", "tau[1]", "arm", "tau[1]") in single
    assert Wire("controller", "tau", "arm", "tau") in grouped


def test_junction_signs_come_from_the_junction_gains():
    signs = {(w.source, w.destination): w.sign for w in connections(tc.closed_loop("ct"))}
    assert signs[("trajectory", "tracking_error")] == "+"
    assert signs[("arm", "tracking_error")] == "-"
    assert signs[("arm", "rate_error")] == "-"
    assert signs[("controller", "arm")] == ""


def test_reference_as_input_is_drawn_from_an_inputs_node():
    dot = diagram_dot("ct", reference="input")
    assert '"input" -> "tracking_error" [label="q_d"' in dot
    assert '"input" -> "controller" [label="ddq_d"' in dot
    assert '"trajectory"' not in dot


def test_explicit_connections_with_gains_and_renamed_signals():
    # A plant y = x, x' = u under u = -2 y, wired explicitly: the picture
    # must show the renaming and the gain, read from connect_map.
    plant = ct.ss(0, 1, 1, 0, inputs="u", outputs="y", states="x", name="plant")
    gain = ct.nlsys(None, lambda t, x, u, params: 2 * u, inputs="v",
                    outputs="w", name="gain")
    loop = ct.interconnect([plant, gain],
                           connections=[["gain.v", "plant.y"], ["plant.u", "-gain.w"]],
                           outlist=["plant.y"], name="loop")
    wires = {(w.source, w.destination): w for w in connections(loop)}
    assert wires[("plant", "gain")].destination_signal == "v"
    assert wires[("gain", "plant")].gain == -1.0
    dot = diagram_dot(loop, outputs=True)
    assert '"plant" -> "gain" [label="y \u2192 v"' in dot
    assert '"gain" -> "plant" [label="-1 \u00b7 w \u2192 u"' in dot
    assert '"plant" -> "output" [label="y"' in dot


def test_diagram_dot_accepts_law_numbers_and_describes_blocks():
    dot = diagram_dot(4)
    assert dot.startswith('digraph "closed_loop[pid]" {')
    assert re.search(r'"arm" \[label="arm\\nstates: q, dq"', dot)
    assert re.search(r'"controller" \[label="controller\\nstatic"', dot)
    # The plant's outputs close the loop; they are kept out of the ranking.
    assert '"arm" -> "controller" [label="q", constraint=false]' in dot
    assert '"controller" -> "arm" [label="tau"]' in dot


def test_bad_arguments_are_clear():
    with pytest.raises(TypeError, match="InterconnectedSystem"):
        connections(tc.arm_system())
    with pytest.raises(tc.ParameterError, match="unknown control law"):
        diagram_dot("pidd")
    with pytest.raises(ValueError, match="rankdir"):
        diagram_dot("ct", rankdir="sideways")


def test_render_without_graphviz_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(FileNotFoundError, match="apt-get install graphviz"):
        render_dot(diagram_dot("ct"), tmp_path / "ct.svg")
    assert not list(tmp_path.iterdir())


@needs_dot
def test_rendered_svg_has_one_node_per_block_and_one_edge_per_wire(tmp_path):
    system = tc.closed_loop("pid")
    path = render_dot(diagram_dot(system), tmp_path / "pid.svg")
    svg = path.read_text()
    titles = re.findall(r"<title>([^<]*)</title>", svg)
    nodes = {t for t in titles if "&#45;&gt;" not in t and t != "closed_loop[pid]"}
    edges = [t for t in titles if "&#45;&gt;" in t]
    assert nodes == {b.name for b in system.syslist}
    assert len(edges) == len([w for w in connections(system) if w.destination != "output"])


@needs_dot
def test_dot_errors_are_reported(tmp_path):
    with pytest.raises(RuntimeError, match="dot failed"):
        render_dot("digraph { a -> }", tmp_path / "bad.svg")
    assert not list(tmp_path.iterdir())
