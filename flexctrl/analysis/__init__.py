"""What a run or a closed loop tells: metrics of runs (peaks, settling, RMS), the
comparison with doing nothing, the closed loop's modes, and det A maps."""

from .comparison import AxisComparison, VSComparison, compare_runs
from .decay_fit import DecayFit, fit_base_decay, fit_decay
from .metrics import (
    GrossMotionMetrics,
    VSMetrics,
    gross_motion_metrics,
    gross_motion_table,
    metrics_table,
    push_start_of,
    rms_deviation,
    settling_time,
    vs_metrics,
)
from .modes import ClosedLoopModes, Mode, closed_loop_modes
from .singularity import det_A, det_A_grid, det_A_many
from .tuning import DAMPING_CANDIDATES, DampingChoice, tune_vs_damping

__all__ = [
    "DAMPING_CANDIDATES",
    "AxisComparison",
    "ClosedLoopModes",
    "DampingChoice",
    "DecayFit",
    "GrossMotionMetrics",
    "Mode",
    "VSComparison",
    "VSMetrics",
    "closed_loop_modes",
    "compare_runs",
    "det_A",
    "det_A_grid",
    "det_A_many",
    "fit_base_decay",
    "fit_decay",
    "gross_motion_metrics",
    "gross_motion_table",
    "metrics_table",
    "push_start_of",
    "rms_deviation",
    "settling_time",
    "tune_vs_damping",
    "vs_metrics",
]
