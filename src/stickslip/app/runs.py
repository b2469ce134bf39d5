"""What the app computes, through the library's public API (no Dash here).

One run of the Explore view is :func:`stickslip.simulate` on the compiled
engine; its metrics are the ones ``stickslip simulate`` writes to
``summary.json`` (:func:`~stickslip.analysis.metrics.stick_slip_metrics` and,
in closed loop, :func:`~stickslip.analysis.tracking.tracking_metrics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Metrics table of the Explore view: (key, label, kind for the display unit, source block).  A
#: "tracking" value (closed loop, ``summary.json``'s ``tracking``) falls back to ``metrics`` in open loop;
#: the closed-loop peak is the one before the first WOB/reference step, as in the paper's §4.3.
METRIC_ROWS = (
    ("startup_stick_s", "initial stick", "time", "tracking"),
    ("peak_bit_rad_s", "peak bit speed", "speed", "tracking"),
    ("settling_time_2pct_s", "settling time (2 %)", "time", "tracking"),
    ("ssi", "SSI, second half", None, "metrics"),
    ("stick_fraction", "stick fraction, second half", None, "metrics"),
    ("n_stick_events", "stick events", None, "metrics"),
    ("period_s", "stick-slip period (last)", "time", "metrics"),
    ("peak_torque_top_Nm", "peak top torque", "torque", "tracking"),
)


@dataclass
class Run:
    """One simulated scenario and its metrics.

    Attributes
    ----------
    result : stickslip.results.Result
    metrics : dict
        ``{key: value in SI}`` for every row of :data:`METRIC_ROWS` (NaN when it does not apply).
    elapsed_s : float
        Wall time of the simulation [s].
    """

    result: object
    metrics: dict
    elapsed_s: float


def metrics_of(result) -> dict[str, float]:
    """The :data:`METRIC_ROWS` values of a result, in SI (as in ``summary.json``)."""
    from stickslip.analysis.metrics import stick_slip_metrics
    from stickslip.analysis.tracking import tracking_metrics

    blocks = {"metrics": stick_slip_metrics(result)}
    blocks["tracking"] = tracking_metrics(result) if "omega_ref_rad_s" in result.columns else {}
    out = {}
    for key, _, _, block in METRIC_ROWS:
        value = blocks[block].get(key, blocks["metrics"].get(key, float("nan")))
        if key == "peak_torque_top_Nm" and not blocks["tracking"]:
            value = float(np.max(np.abs(result.torque_top)))
        out[key] = float(value) if value is not None else float("nan")
    return out


def app_engine(scenario) -> str:
    """The engine the app runs: ``"contact"`` for a string in a ``[well]`` (friction on every node), else ``"fast"``."""
    return "contact" if scenario.spec.well is not None else "fast"


def simulate(scenario) -> Run:
    """Simulate on :func:`app_engine` (``stickslip.simulate(scenario, engine=app_engine(scenario))``)."""
    import time

    import stickslip

    tic = time.perf_counter()
    result = stickslip.simulate(scenario, engine=app_engine(scenario))
    return Run(result=result, metrics=metrics_of(result), elapsed_s=time.perf_counter() - tic)


def shown(value: float, kind: str | None, units: str) -> float:
    """A SI value in the display unit (rpm, kft·lbf, klbf in field units; kN·m, kN in SI)."""
    from stickslip.display import axis_factor

    if kind is None or not math.isfinite(value):
        return value
    return value * axis_factor(kind, units)


def unit_text(kind: str | None, units: str) -> str:
    """The display unit of a kind ('' for a ratio)."""
    from stickslip.display import axis_unit

    return "" if kind is None else axis_unit(kind, units)


def fmt(value: float, kind: str | None = None) -> str:
    """A metric as the table shows it."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if kind is None and float(value).is_integer() and abs(value) < 1e6:
        return f"{int(value)}"
    return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"


class MapStudyOf:
    """A map study made in the app (the attributes :func:`~stickslip.analysis.maps.run_map` reads).

    Parameters
    ----------
    scenario : Scenario
        One controller on the edited plant.
    x, y : (str, ndarray)
        Batch parameter name and its values.
    """

    def __init__(self, scenario, x, y, name: str = "app-map") -> None:
        self.scenarios = [scenario]
        self.axes = {"x": x, "y": y}
        self.engine = app_engine(scenario)
        self.metric = "ssi"
        self.name = name
        self.description = ""


def run_map_rows(scenario, x, y, chunks: int = 1, on_chunk=None):
    """A map of one controller through :func:`stickslip.analysis.maps.run_map`, in row chunks.

    Parameters
    ----------
    scenario : Scenario
    x, y : (str, ndarray)
        The two axes (batch parameter names and values).
    chunks : int
        Pieces of the y axis computed one after the other (progress between them).
    on_chunk : callable, optional
        ``on_chunk(done_points)`` after each piece.

    Returns
    -------
    pandas.DataFrame
        The rows of ``run_map`` for the whole grid.
    """
    import pandas as pd

    from stickslip.analysis.maps import run_map

    frames = []
    pieces = [p for p in np.array_split(np.asarray(y[1]), max(1, min(chunks, len(y[1])))) if p.size]
    for piece in pieces:
        frames.append(run_map(MapStudyOf(scenario, x, (y[0], piece))))
        if on_chunk is not None:
            on_chunk(len(x[1]) * piece.size)
    return pd.concat(frames, ignore_index=True)
