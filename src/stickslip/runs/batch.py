"""Batches of simulations: one scenario, many parameter overrides, one metrics row each.

The parameters are those of :mod:`stickslip.runs.overrides`; each row holds
the override values, the :data:`~stickslip.runs.chunks.METRICS` columns and
``status`` / ``status_code`` (:mod:`stickslip.runs.outcomes`: a failed run is
a row, never an aborted batch, on every engine).
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from stickslip.runs.chunks import metric_columns
from stickslip.runs.checks import check_count, check_scenario
from stickslip.runs.engines import batch_engine, check_engine, check_supported, setup_for
from stickslip.runs.executors import execute
from stickslip.runs.overrides import check_overrides

__all__ = ["ROW_STATUS", "simulate_batch"]

#: Status columns of every batch row, after the metrics.
ROW_STATUS = ("status", "status_code")


def simulate_batch(
    scenario,
    overrides: dict[str, Iterable[float]],
    engine: str | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    chunk_size: int | None = None,
    workers: int | None = None,
    timeseries: bool = False,
):
    """Simulate one scenario per index of the override arrays.

    Parameters
    ----------
    scenario : Scenario
        Base scenario (from :func:`stickslip.load_scenario`; its
        :meth:`~stickslip.scenario.Scenario.with_overrides` settings apply).
    overrides : dict
        Parameter name (see :data:`stickslip.runs.overrides.PARAMETERS`) → equal-length arrays.
    engine : {"fast", "reference", "contact"}, optional
        Default :func:`~stickslip.runs.engines.batch_engine`: ``"contact"`` (friction against the wellbore at
        every node, every run) on a scenario with a ``[well]`` table, else ``"fast"``.
    executor : {"local", "dask"}
    scheduler : str, optional
        Dask scheduler address; a LocalCluster when None.
    chunk_size, workers : int, optional
        Rows per task, local processes.
    timeseries : bool
        Add a ``timeseries`` column (dict of arrays; ``None`` for a failed run) to every row.

    Returns
    -------
    pandas.DataFrame
        One row per scenario, in input order: the override columns, the
        :data:`~stickslip.runs.chunks.METRICS` columns (on ``"contact"`` also
        :data:`~stickslip.runs.chunks.CONTACT_METRICS`: the top-torque swing), ``status`` (``"ok"`` or ``"error: …"``) and
        ``status_code`` (0 ok, a :class:`~stickslip.sim.status.Status` value,
        or -1 for a Python exception).

    Raises
    ------
    StickslipInputError
        Bad overrides, or a scenario the engine does not take (checked on the
        first row before any run starts).
    """
    import pandas as pd

    check_scenario(scenario)
    engine = check_engine(engine or batch_engine(scenario))
    chunk_size, workers = check_count(chunk_size, "chunk_size"), check_count(workers, "workers")
    arrays, n = check_overrides(overrides)
    names = list(arrays)
    table = np.column_stack([arrays[k] for k in names])
    # refuse bad combinations and unsupported laws / top drives before starting workers
    check_supported(setup_for(scenario, dict(zip(names, table[0])), 0, engine), engine)
    done = execute(scenario, names, table, engine, executor, scheduler, chunk_size, workers, timeseries)
    rows = [row for index in sorted(done) for row in done[index]]
    columns = [*names, *metric_columns(engine), *ROW_STATUS, *(["timeseries"] if timeseries else [])]
    return pd.DataFrame(rows, columns=columns)
