"""A picture of a block diagram, drawn from the diagram's own connection list.

:func:`diagram_dot` reads the subsystems and the connection matrices of a
:class:`control.InterconnectedSystem` (``syslist``, ``connect_map``,
``input_map``, ``output_map``) and writes them as Graphviz DOT text: one
node per block, one arrow per wire, each arrow labelled with the signal it
carries.  Nothing is drawn by hand, so the picture cannot drift from the
model that :func:`~twolink_ctl.simulate` runs.

The two channels of a joint signal (``q[0]``, ``q[1]``) travel together and
are drawn as one arrow labelled ``q``.  Arrows into a summing junction carry
the junction's sign (``+`` or ``-``) at their head, as in a textbook block
diagram.

:func:`connections` gives the same wiring as a list, and
:func:`render_dot` turns DOT text into an SVG, PNG or PDF file with the
Graphviz ``dot`` program.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import control as ct
import numpy as np

from .files import atomic_path

__all__ = ["Wire", "connections", "diagram_dot", "render_dot"]

#: Names used for the closed loop's own inputs and outputs in :class:`Wire`.
EXTERNAL_INPUT, EXTERNAL_OUTPUT = "input", "output"

_CHANNEL = re.compile(r"^(?P<base>.*)\[(?P<index>\d+)\]$")


@dataclass(frozen=True)
class Wire:
    """One connection of a block diagram, from an output to an input.

    Attributes
    ----------
    source : str
        Name of the block whose output drives the wire, or ``"input"`` for
        an input of the whole diagram.
    signal : str
        The signal's name at the source, e.g. ``"q"`` (channels grouped) or
        ``"q[0]"``.
    destination : str
        Name of the block whose input the wire drives, or ``"output"`` for
        an output of the whole diagram.
    destination_signal : str
        The input's name at the destination (the same as `signal` when the
        diagram is wired by name).
    gain : float
        The factor the interconnection applies (1 unless a connection was
        given as e.g. ``"-arm.q"``).
    sign : str
        ``"+"`` or ``"-"`` where the destination is a summing junction (a
        static linear block whose output is a signed sum of its inputs),
        else ``""``.
    """

    source: str
    signal: str
    destination: str
    destination_signal: str
    gain: float = 1.0
    sign: str = ""


def connections(system, group_channels=True):
    """The wires of an interconnected system, read from its connection maps.

    Parameters
    ----------
    system : control.InterconnectedSystem
        For example ``tc.closed_loop("pid")``.
    group_channels : bool
        Merge the channels of a vector signal (``q[0]``, ``q[1]``) into one
        wire named ``q`` when they run between the same two blocks with the
        same gain and sign (default).  ``False`` lists every channel.

    Returns
    -------
    list of Wire
        Internal wires (block to block) in the order of the destination
        blocks' inputs, then wires from the diagram's inputs, then wires to
        its outputs.

    Examples
    --------
    >>> import twolink_ctl as tc
    >>> [(w.source, w.signal, w.destination)
    ...  for w in connections(tc.closed_loop("ct")) if w.destination == "arm"]
    [('controller', 'tau', 'arm')]
    """
    if not isinstance(system, ct.InterconnectedSystem):
        raise TypeError(f"expected a control.InterconnectedSystem, got "
                        f"{type(system).__name__}")
    inputs = _channels(system.syslist, "input_labels")
    outputs = _channels(system.syslist, "output_labels")
    wires = []
    for i, j in zip(*np.nonzero(system.connect_map)):
        wires.append(_wire(outputs[j], inputs[i], system.connect_map[i, j], system))
    for i, k in zip(*np.nonzero(system.input_map)):
        source = (EXTERNAL_INPUT, system.input_labels[k])
        wires.append(_wire(source, inputs[i], system.input_map[i, k], system))
    stacked = outputs + inputs      # output_map's columns: outputs, then inputs
    for k, j in zip(*np.nonzero(system.output_map)):
        destination = (EXTERNAL_OUTPUT, system.output_labels[k])
        wires.append(_wire(stacked[j], destination, system.output_map[k, j], system))
    return _grouped(wires) if group_channels else wires


def diagram_dot(system, scenario=None, reference="trajectory", outputs=False,
                rankdir="LR"):
    """Graphviz DOT text of a block diagram, generated from its connections.

    Parameters
    ----------
    system : control.InterconnectedSystem, or a law (str, int or Law)
        A diagram, or the name of a law, whose closed loop
        (:func:`~twolink_ctl.closed_loop`) is drawn.
    scenario : Scenario, optional
        Used only when `system` is a law.
    reference : {"trajectory", "input"}
        Used only when `system` is a law; see :func:`~twolink_ctl.closed_loop`.
    outputs : bool
        Also draw the diagram's outputs as arrows into an ``outputs`` node
        (off by default: every signal of the closed loop is an output, which
        clutters the picture).
    rankdir : {"LR", "TB"}
        Graphviz layout direction: left to right (default) or top to bottom.

    Returns
    -------
    str
        A ``digraph`` whose nodes are the blocks (with their states, or
        "static" for blocks without state) and whose edges are the wires,
        labelled with signal names.  Render it with :func:`render_dot` or
        any Graphviz tool.

    Examples
    --------
    >>> dot = diagram_dot("pid")
    >>> dot.splitlines()[0]
    'digraph "closed_loop[pid]" {'
    >>> '"integrator" -> "controller" [label="eps"' in dot
    True
    """
    if not isinstance(system, ct.InterconnectedSystem):
        from .diagram import closed_loop       # late: diagram imports blocks only
        system = closed_loop(system, scenario, reference)
    if rankdir not in ("LR", "TB"):
        raise ValueError(f"rankdir must be 'LR' or 'TB', got {rankdir!r}")
    wires = [w for w in connections(system)
             if outputs or w.destination != EXTERNAL_OUTPUT]
    lines = [f"digraph {_quote(system.name)} {{",
             f"  graph [rankdir={rankdir}, label={_quote(system.name)}, "
             'labelloc=t, fontname="Helvetica", fontsize=14, nodesep=0.5, ranksep=0.7];',
             '  node [fontname="Helvetica", fontsize=12];',
             '  edge [fontname="Helvetica", fontsize=11];']
    for block in system.syslist:
        lines.append(f"  {_quote(block.name)} [{_node_style(block)}];")
    ends = {w.source for w in wires} | {w.destination for w in wires}
    for end in (EXTERNAL_INPUT, EXTERNAL_OUTPUT):
        if end in ends:
            lines.append(f"  {_quote(end)} [label={_quote(end + 's')}, "
                         "shape=plaintext, fontcolor=gray30];")
    loop_breakers = _feedback_blocks(system, wires)
    for wire in wires:
        attributes = [f"label={_quote(_edge_label(wire))}"]
        if wire.source in loop_breakers:
            # A feedback wire: leave it out of the left-to-right ranking, so
            # the forward path reads reference -> controller -> plant.
            attributes.append("constraint=false")
        if wire.sign:
            glyph = "+" if wire.sign == "+" else "\u2212"      # a real minus sign
            attributes.append(f"headlabel={_quote(glyph)}")
            attributes.append("labelfontsize=16, labeldistance=1.4")
        lines.append(f"  {_quote(wire.source)} -> {_quote(wire.destination)} "
                     f"[{', '.join(attributes)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def render_dot(dot, path, format=None):
    """Render DOT text to a file with the Graphviz ``dot`` program.

    Parameters
    ----------
    dot : str
        DOT text, e.g. from :func:`diagram_dot`.
    path : str or Path
        The file to write; written to a temporary name and renamed, so a
        failure leaves no partial file.
    format : str, optional
        ``"svg"``, ``"png"``, ``"pdf"``, ...; by default the suffix of `path`.

    Returns
    -------
    Path
        `path`.

    Raises
    ------
    FileNotFoundError
        If Graphviz's ``dot`` is not installed (Debian/Ubuntu: ``apt-get
        install graphviz``).
    RuntimeError
        If ``dot`` rejects the text (its message is included).
    """
    path = Path(path)
    format = (format or path.suffix.lstrip(".")).lower()
    if not format:
        raise ValueError(f"cannot tell the output format of {str(path)!r}: "
                         "give a suffix such as .svg or format='svg'")
    program = shutil.which("dot")
    if program is None:
        raise FileNotFoundError("Graphviz 'dot' program not found; install "
                                "Graphviz (Debian/Ubuntu: apt-get install graphviz)")
    with atomic_path(path) as tmp:
        done = subprocess.run([program, f"-T{format}", "-o", str(tmp)],
                              input=dot, text=True, capture_output=True)
        if done.returncode != 0:
            raise RuntimeError(f"dot failed: {done.stderr.strip()}")
    return path


# -- helpers -----------------------------------------------------------------

def _channels(blocks, attribute):
    """``[(block name, signal label)]`` for every input or output, stacked."""
    return [(block.name, label) for block in blocks
            for label in getattr(block, attribute)]


def _wire(source, destination, gain, system):
    return Wire(source=source[0], signal=source[1], destination=destination[0],
                destination_signal=destination[1], gain=float(gain),
                sign=_junction_sign(system, destination, gain))


def _junction_sign(system, destination, gain):
    """``"+"``/``"-"`` if `destination` is an input of a summing junction."""
    name, label = destination
    if name in (EXTERNAL_INPUT, EXTERNAL_OUTPUT):
        return ""
    block = system.syslist[system.syslist_index[name]]
    if not _is_summing_junction(block):
        return ""
    column = np.asarray(block.D)[:, block.input_index[label]] * gain
    nonzero = column[column != 0]
    if nonzero.size == 0:
        return ""
    if np.all(nonzero > 0):
        return "+"
    return "-" if np.all(nonzero < 0) else ""


def _feedback_blocks(system, wires):
    """Blocks whose outgoing wires close the loops of the diagram.

    Every loop of a well-posed diagram passes through a block with state
    (otherwise it would be an algebraic loop).  Taking such blocks from the
    end of the block list (the plant comes last in signal-flow order) until
    no loop is left gives the feedback wires of a textbook picture.
    """
    edges = {(w.source, w.destination) for w in wires}
    chosen = set()

    def reaches(start, goal):
        seen, todo = set(), [start]
        while todo:
            node = todo.pop()
            for a, b in edges:
                if a == node and a not in chosen and b not in seen:
                    if b == goal:
                        return True
                    seen.add(b)
                    todo.append(b)
        return False

    for block in reversed(system.syslist):
        if not any(reaches(b.name, b.name) for b in system.syslist):
            break
        if block.nstates and reaches(block.name, block.name):
            chosen.add(block.name)
    return chosen


def _is_summing_junction(block):
    # What ct.summing_junction builds: a memoryless linear block whose every
    # gain is +1, -1 or 0.
    if not isinstance(block, ct.StateSpace) or block.nstates != 0:
        return False
    gains = np.asarray(block.D)
    return bool(np.all(np.isin(gains, (-1.0, 0.0, 1.0))))


def _grouped(wires):
    """Merge channel wires ``x[0]``, ``x[1]`` that run side by side."""
    groups, order = {}, []
    for wire in wires:
        src, dst = _CHANNEL.match(wire.signal), _CHANNEL.match(wire.destination_signal)
        key = (wire.source, src.group("base") if src else wire.signal,
               wire.destination, dst.group("base") if dst else wire.destination_signal,
               wire.gain, wire.sign)
        if key not in groups:
            groups[key] = []
            order.append(key)
        groups[key].append(wire)
    merged = []
    for key in order:
        members = groups[key]
        if len(members) == 1:
            merged.append(members[0])
        else:
            source, signal, destination, destination_signal, gain, sign = key
            merged.append(Wire(source, signal, destination, destination_signal,
                               gain, sign))
    return merged


def _edge_label(wire):
    label = wire.signal
    if wire.destination_signal != wire.signal and wire.destination != EXTERNAL_OUTPUT \
            and wire.source != EXTERNAL_INPUT:
        label = f"{wire.signal} \u2192 {wire.destination_signal}"
    if wire.gain != 1.0 and not wire.sign:
        label = f"{wire.gain:g} \u00b7 {label}"
    return label


def _node_style(block):
    if _is_summing_junction(block):
        return (f"label={_quote(block.name + chr(10) + chr(0x3a3))}, shape=ellipse, "
                'style=filled, fillcolor="#eef3fb"')
    if block.nstates:
        bases = []
        for label in block.state_labels:
            match = _CHANNEL.match(label)
            base = match.group("base") if match else label
            if base not in bases:
                bases.append(base)
        detail = "states: " + ", ".join(bases)
        fill = "#fdf1e0"
    else:
        detail = "static" if block.ninputs else "source"
        fill = "#eef7ee"
    return (f"label={_quote(block.name + chr(10) + detail)}, shape=box, "
            f'style="rounded,filled", fillcolor="{fill}"')


def _quote(text):
    escaped = str(text).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'
