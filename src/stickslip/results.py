"""The result of a simulation: time series on a uniform grid plus the exact events."""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Columns every time series has, in file order.
BASE_COLUMNS = ("t_s", "omega_top_rad_s", "omega_bit_rad_s", "torque_top_Nm", "torque_bit_Nm", "wob_N")


@dataclass(frozen=True)
class Event:
    """A stick/slip transition of the bit.

    Attributes
    ----------
    t : float
        Time [s].
    kind : str
        ``"slip"`` (bit starts to move), ``"stick"`` (bit stops and stays
        stuck) or ``"reverse"`` (bit passes through zero speed and turns
        backwards or forwards again without sticking).
    """

    t: float
    kind: str


@dataclass(frozen=True)
class Phase:
    """An interval in one mode: ``"stick"``, ``"slip+"`` or ``"slip-"`` [s]."""

    t0: float
    t1: float
    mode: str


@dataclass
class Result:
    """Time series, events and phases of one simulation.

    Attributes
    ----------
    t : ndarray
        Uniform output grid [s], first point 0, last point the duration.
    columns : dict of str to ndarray
        Time series named with their unit (``omega_bit_rad_s`` …), ``t_s`` first.
    states : ndarray, shape (len(t), m)
        Plant state in the paper's order (the fast engine builds it on first
        access: the columns do not need it).
    controller_states : ndarray, shape (len(t), k)
        Internal states of the top-drive input (built with ``states``).
    events : list of Event
        Exact transition times.
    phases : list of Phase
        Mode intervals covering ``[0, duration]``.
    peaks : list of tuple
        ``(t [s], omega_bit [rad/s])`` at every local maximum of the bit speed
        while slipping forward, located by root finding.
    meta : dict
        Engine settings and parameters (SI), for summaries.
    """

    t: np.ndarray
    columns: dict[str, np.ndarray]
    states: np.ndarray
    controller_states: np.ndarray
    events: list[Event]
    phases: list[Phase]
    peaks: list[tuple[float, float]] = field(default_factory=list)
    meta: dict[str, object] = field(default_factory=dict)
    #: ``() -> (states, controller_states)``: an engine that has not built the full state arrays
    #: passes ``states = controller_states = None`` and this; they are built on first access.
    state_source: Callable[[], tuple[np.ndarray, np.ndarray]] | None = field(default=None, repr=False,
                                                                             compare=False)

    def __post_init__(self) -> None:
        if self.states is None and self.state_source is not None:
            del self.__dict__["states"], self.__dict__["controller_states"]

    def __getattr__(self, name: str) -> np.ndarray:
        if name in ("states", "controller_states"):
            source = self.__dict__.get("state_source")
            if source is None:
                raise AttributeError(name)
            self.__dict__["states"], self.__dict__["controller_states"] = source()
            self.__dict__["state_source"] = None
            return self.__dict__[name]
        # Short names for the common columns: result.omega_bit, result.torque_top, ...
        cols = self.__dict__.get("columns", {})
        for suffix in ("_rad_s", "_Nm", "_N", "_s"):
            if name + suffix in cols:
                return cols[name + suffix]
        raise AttributeError(name)

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1])

    def stick_intervals(self) -> list[tuple[float, float]]:
        """``(start, end)`` of every stick phase [s]."""
        return [(p.t0, p.t1) for p in self.phases if p.mode == "stick"]

    def write_timeseries(self, path: Path) -> None:
        """Write the columns as CSV (header = column names)."""
        names = list(self.columns)
        data = np.column_stack([self.columns[n] for n in names])
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")

    def write_events(self, path: Path) -> None:
        """Write ``t_s,kind`` rows, one per transition."""
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["t_s", "kind"])
            for ev in self.events:
                writer.writerow([f"{ev.t:.10g}", ev.kind])
