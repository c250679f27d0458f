"""Studies of a scenario: its closed loop linearized (`linearize`), the chapter's
predicted poles (`predictions`) and sweeps of its parameters on Dask (`sweep`)."""

from drake_control.analysis.linearize import (
    EPSILON,
    Linearization,
    Mode,
    assign_nearest,
    continuous_mode,
    format_report,
    linearize,
    operating_point,
)

__all__ = [
    "EPSILON",
    "Linearization",
    "Mode",
    "assign_nearest",
    "continuous_mode",
    "format_report",
    "linearize",
    "operating_point",
]
