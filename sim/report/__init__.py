"""The thesis's figures from traces: PNG files and one HTML page (``minitaxis report``).

Input: a directory written by ``minitaxis sim --out DIR`` (``summary.json``,
which names each run's trace CSV and describes each scenario's field, peak
and zones), or one trace CSV written by ``minitaxis run --log`` (with the
peak given, since a robot's log does not know where the source is).

Figures, per scenario (the thesis's figures 4-10, section 5.2):

===================== ===================================================================
file                  content
===================== ===================================================================
``*-trajectories``    the paths over the field as a heat map (the reading facing the
                      source, when the field is known), the source, the 1 m capture zone
                      and 0.1 m disc, start markers pointing along the start heading;
                      beside it a zoom on the 0.5 m around the source (the 0.1 m disc and
                      the last metres of every path); the key below both
``*-xy``              x(t) and y(t) of every run, the peak's coordinates dashed
``*-bars``            per run (labelled start, heading, seed up to 40 runs): arrival in
                      the 1 m zone, first 0.1 m crossing (marked "n.r." when never),
                      retention
``*-actions``         share of decisions choosing action 0, by heading-error bin
                      (heading minus bearing to the peak), with the decision counts; not
                      drawn for a controller without actions
===================== ===================================================================

One module per job: :mod:`sim.report.loading` (the input, as studies),
:mod:`sim.report.figures` (matplotlib, optional: the ``plot`` extra) and
:mod:`sim.report.page` (the HTML page, and writing every file). The names below
are the package's API.
"""

from sim.report.figures import FIGURES, figures_of
from sim.report.loading import (ReportError, Run, Study, field_from_description, load_log,
                                load_sim_dir, read_trace)
from sim.report.page import page, write_report

__all__ = ["ReportError", "Run", "Study", "load_sim_dir", "load_log", "read_trace",
           "field_from_description", "write_report", "page", "FIGURES", "figures_of"]
