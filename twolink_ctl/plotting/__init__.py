"""Every figure of the toolbox: one style, the figures of a run, of the analysis, the GIF.

==================  ===========================================================
module              what it holds
==================  ===========================================================
:mod:`.style`       the palette (joints, laws), titles, making and saving figures
:mod:`.formulas`    one mathtext parser shared by every figure of a process
:mod:`.run`         the figures of one simulation run and :func:`save_run_figures`
:mod:`.compare`     several runs on shared axes, labelled by what differs
:mod:`.analysis`    pole map, Bode, Nyquist, margins, Ki sweep
:mod:`.sweep`       a metric of a parameter sweep against the swept parameter
:mod:`.animation`   the arm moving, streamed to a GIF
==================  ===========================================================

Figures are plain :class:`matplotlib.figure.Figure` objects on an Agg
canvas, not pyplot's (nothing to close, nothing global); inside
``with plotting.pyplot_figures():`` they are pyplot figures, for
``plt.show()``.

Examples
--------
>>> import twolink_ctl as tc
>>> from twolink_ctl import plotting
>>> result = tc.simulate("pid", tf=1.0, samples=101)
>>> fig = plotting.errors_figure(result)
>>> fig.axes[0].get_ylabel()
'tracking error $e = q_d - q$ [rad]'
"""

from .analysis import (FIGURE_NAMES, analysis_figure_groups, analysis_figure_names,
                       bode_figure, ki_sweep_figure, margins_figure, nyquist_figure, pole_map,
                       save_analysis_figures)
from .animation import DEFAULT_FPS, MAX_FRAMES, GifWriter, arm_animation, save_arm_gif
from .compare import comparison_errors_figure, run_labels, run_styles
from .run import (FIGURES, OPTIONAL_FIGURES, angles_figure, error_norm, errors_figure,
                  figure_function, figure_groups, figures_of,
                  nominal_torque, phase_figure, save_run_figures, summary_figure,
                  tool_desired_figure, tool_path_figure, torques_figure, velocities_figure)
from .style import (DESIRED_STYLE, DPI, JOINT_STYLES, LAW_STYLES, PALETTE, TOOL_STYLE,
                    figure_title, law_style, pyplot_figures, save_figure, scenario_note)

__all__ = [
    "FIGURES", "FIGURE_NAMES", "DEFAULT_FPS", "MAX_FRAMES", "DPI",
    "JOINT_STYLES", "DESIRED_STYLE", "TOOL_STYLE", "LAW_STYLES", "PALETTE",
    "angles_figure", "velocities_figure", "phase_figure", "tool_desired_figure",
    "tool_path_figure", "torques_figure", "errors_figure", "summary_figure",
    "comparison_errors_figure", "run_labels", "run_styles",
    "pole_map", "bode_figure", "nyquist_figure", "margins_figure", "ki_sweep_figure",
    "save_analysis_figures", "analysis_figure_names", "analysis_figure_groups",
    "save_run_figures", "figure_groups", "figures_of", "figure_function",
    "OPTIONAL_FIGURES", "save_figure",
    "arm_animation", "save_arm_gif", "GifWriter",
    "figure_title", "scenario_note", "law_style", "pyplot_figures",
    "nominal_torque", "error_norm",
]
