r"""The controller's own states: the figure of a law with a memory.

A law with states of its own (:attr:`~twolink_ctl.Law.states`: a filter's
state, an integral, estimated masses) or blocks that bring states shows
them against time, one panel per state, every entry a line:
``LAW_states.png`` beside the run's other figures.

Examples
--------
>>> import twolink_ctl as tc
>>> law = tc.Law("own-integral", lambda s, m, g, x: g.kp * s["e"] + g.ki * x["eps"],
...              reads=("e",), states={"eps": 2},
...              derivative=lambda s, x, m, g: {"eps": s["e"]})
>>> fig = law_states_figure(tc.simulate(law, tf=1.0, samples=11))
>>> fig.axes[0].get_ylabel()
'eps'
"""

from __future__ import annotations

from .style import TIME_LABEL, figure_title, legend_outside, new_figure, styled

__all__ = ["law_states_figure", "has_law_states"]


def has_law_states(result):
    """Whether `result` has controller states to show."""
    return bool(getattr(result, "states", None))


@styled
def law_states_figure(result):
    """Each of the controller's own states against time [s], one panel per state.

    The unit of a state is the law's to say (in its docs); the panels are
    labelled with the states' names.  Raises ``ValueError`` for a run without
    such states (:func:`has_law_states`).
    """
    if not has_law_states(result):
        raise ValueError(f"law {result.law.name} has no states of its own to draw")
    names = list(result.states)
    fig, axes = new_figure(len(names), 1, size=(8.0, 1.2 + 2.2 * len(names)), sharex=True)
    for ax, name in zip(axes, names):
        values = result.states[name]
        for row in range(len(values)):
            ax.plot(result.t, values[row], label=f"{name}[{row}]")
        ax.set_ylabel(name)
        legend_outside(ax)
    axes[-1].set_xlabel(TIME_LABEL)
    axes[0].set_title(figure_title("The controller's own states", result))
    return fig
