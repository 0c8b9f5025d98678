"""`dgail report`: the paper's figures and tables from run directories (metrics.csv, config.json
and the `dgail eval` results in each run), with matplotlib.

- runs.py: finding run directories and telling them apart by their config.json
- results.py: what a run holds (its success curve, its evaluations)
- plots.py, tables.py, previews.py: the figures, the markdown tables, the rollout GIFs
- build.py: build_report, everything above for the runs found in the given paths
- quality.py: Experiment V's success per kind of demonstrations (build_quality_report)
"""

from dgail.report.build import build_report
from dgail.report.plots import (LEGEND_INSIDE, _finish, _pyplot, place_legend,
                                point_epoch_labels)
from dgail.report.quality import build_quality_report
from dgail.report.results import (Curve, demos_points, epochs_text, read_heldout_success,
                                  read_imitation_evals)
from dgail.report.runs import RunInfo, at_method_defaults, find_runs
from dgail.report.tables import demos_table, imitation_table, milestone_table

__all__ = ["build_report", "build_quality_report", "find_runs", "RunInfo", "at_method_defaults",
           "Curve", "read_imitation_evals", "read_heldout_success", "demos_points",
           "epochs_text", "point_epoch_labels", "place_legend", "LEGEND_INSIDE",
           "milestone_table", "imitation_table", "demos_table", "_finish", "_pyplot"]
