"""Signal names: the wiring of every block diagram in this package.

A two-joint signal ``x`` is the pair of names ``x[0]``, ``x[1]``; blocks that
share a name are connected by it, as wires are in a Simulink picture.

=========  ==========================================  =========
name       meaning                                     unit
=========  ==========================================  =========
q          joint angles                                rad
dq         joint rates                                 rad/s
q_d        desired joint angles                        rad
dq_d       desired joint rates                         rad/s
ddq_d      desired joint accelerations                 rad/s^2
e          tracking error ``q_d - q``                  rad
de         rate error ``dq_d - dq``                    rad/s
eps        integral of the tracking error              rad s
tau        joint torques                               N m
=========  ==========================================  =========
"""

from __future__ import annotations

JOINTS = 2


def indexed(base, n=JOINTS):
    """Return ``[f"{base}[0]", ..., f"{base}[n-1]"]``."""
    return [f"{base}[{i}]" for i in range(n)]
