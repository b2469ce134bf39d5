"""Run the rows of one chunk of a batch table: per-run engines, or the compiled batch kernels.

Every row gets the :data:`METRICS` columns and the ``status`` / ``status_code``
pair of :mod:`stickslip.runs.outcomes`; a failed run gives NaN metrics and
its status, the other rows are unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from stickslip.runs import engines
from stickslip.runs.outcomes import exception_outcome, kernel_statuses, status_text
from stickslip.runs.overrides import STRUCTURAL, RunSetup, noise_seed, run_law, setup_run
from stickslip.sim.status import Status

__all__ = ["CONTACT_METRICS", "DIVERGED", "METRICS", "TIMESERIES", "metric_columns", "result_metrics", "run_chunk"]

#: Metric columns of every batch row.
METRICS = (
    "peak_bit_rad_s",
    "ssi",
    "stick_fraction",
    "n_stick_events",
    "settling_time_s",
    "peak_torque_top_Nm",
)

#: Metric columns the rows of the contact engine add (strings in a real well, e.g. off-bottom stick-slip,
#: where the surface torque swing is what a rig sees; Aarsnes & Shor 2018, eq. 39).
CONTACT_METRICS = ("torque_top_swing_Nm",)


def metric_columns(engine: str) -> tuple[str, ...]:
    """The metric columns of a batch row on ``engine``: :data:`METRICS`, plus :data:`CONTACT_METRICS` on
    ``"contact"``."""
    return METRICS + (CONTACT_METRICS if engine == "contact" else ())


#: Columns kept per row by ``timeseries=True``.
TIMESERIES = ("t_s", "omega_top_rad_s", "omega_bit_rad_s")

#: A bit speed beyond this [rad/s] means the run diverged.
DIVERGED = 1e6


def result_metrics(result, engine: str | None = None) -> dict[str, float]:
    """The batch metrics of one result: the :func:`metric_columns` of its engine.

    Parameters
    ----------
    result : Result
        One run.
    engine : str, optional
        The engine whose row this is (default ``result.meta["engine"]``): on ``"contact"`` the row also keeps
        the top-torque swing (max − min [N·m] over the second half, :data:`CONTACT_METRICS`), computed only
        there.

    Returns
    -------
    dict
        :data:`METRICS` (SSI and stick fraction over the second half), plus :data:`CONTACT_METRICS` on
        ``"contact"``.
    """
    from stickslip.analysis.metrics import stick_slip_metrics
    from stickslip.analysis.tracking import settling_time, step_times

    m = stick_slip_metrics(result)
    settle = float("nan")
    if "omega_ref_rad_s" in result.columns:
        steps = step_times(result)
        settle = settling_time(result, 0.02, (0.0, steps[0] if steps else result.duration + 1.0))
    torque = result.columns["torque_top_Nm"]
    row = {
        "peak_bit_rad_s": float(m["peak_bit_rad_s"]),
        "ssi": float(m["ssi"]),
        "stick_fraction": float(m["stick_fraction"]),
        "n_stick_events": int(m["n_stick_events"]),
        "settling_time_s": float(settle),
        "peak_torque_top_Nm": float(np.max(np.abs(torque))),
    }
    if (result.meta.get("engine") if engine is None else engine) == "contact":
        row["torque_top_swing_Nm"] = float(np.ptp(torque[result.t >= 0.5 * result.duration]))
    return row


def _failed(params: dict, code: int, text: str) -> dict:
    return {**params, **{k: math.nan for k in METRICS + CONTACT_METRICS}, "status": text, "status_code": int(code)}


def _run_one(scenario, params: dict, run_index: int, engine: str, timeseries: bool) -> dict:
    """One run on its engine; any exception becomes the row's status."""
    try:
        res = engines.run_metrics(engines.setup_for(scenario, params, run_index, engine), engine)
        metrics = result_metrics(res, engine)
    except Exception as err:  # the failure policy: the row reports it, the batch goes on
        code, text = exception_outcome(err)
        row = _failed(params, code, text)
        if timeseries:
            row["timeseries"] = None
        return row
    if not math.isfinite(metrics["peak_bit_rad_s"]) or abs(metrics["peak_bit_rad_s"]) > DIVERGED:
        row = _failed(params, Status.DIVERGED, status_text(Status.DIVERGED))
    else:
        row = {**params, **metrics, "status": "ok", "status_code": 0}
    if timeseries:
        row["timeseries"] = {k: res.columns[k] for k in TIMESERIES} if row["status_code"] == 0 else None
    return row


def run_chunk(scenario, names: list[str], values: np.ndarray, engine: str, timeseries: bool = False,
              first_index: int = 0, threads: bool = False) -> list[dict]:
    """Run the rows of one chunk; a failing run gives a row with its ``status`` and ``status_code``.

    Parameters
    ----------
    scenario : Scenario
    names : list of str
        Override names (columns of ``values``).
    values : ndarray, shape (rows, len(names))
    engine : str
        A name of :data:`stickslip.runs.engines.ENGINES`.
    timeseries : bool
        Also return ``t_s``, ``omega_top_rad_s``, ``omega_bit_rad_s`` arrays per row
        (``None`` for a failed run).
    first_index : int
        Batch index of the chunk's first row.
    threads : bool
        Fast engine: spread the chunk's runs over all cores with numba threads.
    """
    values = np.atleast_2d(values)
    if engine == "fast" and not timeseries:
        return _run_chunk_fast(scenario, names, values, first_index, threads)
    return [_run_one(scenario, dict(zip(names, (float(v) for v in vals))), first_index + offset, engine, timeseries)
            for offset, vals in enumerate(values)]


def _metric_rows(out: np.ndarray, members: list[int], params_list: list[dict], rows: list, module,
                 fail_times: np.ndarray | None = None) -> None:
    """Rows of ``members`` from kernel metrics (columns of ``METRIC_NAMES``), in place."""
    from stickslip.sim.common import METRIC_NAMES

    col = {name: j for j, name in enumerate(METRIC_NAMES)}
    col["settling_time_s"] = col["settling_time_2pct_s"]
    statuses = kernel_statuses(module)
    codes = [statuses.get(c, c) for c in out[:, col["status"]].astype(np.int64).tolist()]
    table = out[:, [col[key] for key in METRICS]].tolist()
    i_peak, i_torque, i_events = (METRICS.index(k) for k in ("peak_bit_rad_s", "peak_torque_top_Nm", "n_stick_events"))
    for k, i in enumerate(members):
        code, vals = codes[k], table[k]
        finite = math.isfinite(vals[i_peak]) and math.isfinite(vals[i_torque])
        if code == Status.OK and (not finite or abs(vals[i_peak]) > DIVERGED):
            code = int(Status.DIVERGED)
        if code != Status.OK:
            t = float(fail_times[k]) if fail_times is not None else math.nan
            rows[i] = _failed(params_list[i], code, status_text(code, t if t > 0 else math.nan))
            continue
        vals[i_events] = int(vals[i_events])
        rows[i] = {**params_list[i], **dict(zip(METRICS, vals)), "status": "ok", "status_code": 0}


def _run_chunk_fast(scenario, names: list[str], values: np.ndarray, first_index: int, threads: bool) -> list[dict]:
    """The compiled batch kernels: one prepared model per structural group, many runs each.

    The scenario's schedules are parsed once for the chunk and the kernel
    inputs filled column-wise (:func:`~stickslip.runs.inputs.chunk_inputs`).
    Groups whose top drive :func:`~stickslip.runs.engines.fast_method` sends
    to the Runge–Kutta method, or that the modal preparation refuses, run on
    the compiled Runge–Kutta kernel; its runs of all groups share one call per
    state layout.  A batch that changes the plant (any :data:`STRUCTURAL`
    parameter) needs one model per plant: :func:`~stickslip.runs.plants.modal_per_plant`
    decides from the string's stiffness whether preparing each plant for the
    modal kernel (refined strings, where the explicit Runge–Kutta steps are
    bounded by the fastest mode) or the preparation-free Runge–Kutta kernel
    (the paper's 4-DOF string: 1 000 cases with their own plant scales in
    1.1 s against 4.2 s, metrics within 2e-7) is cheaper.
    """
    from stickslip.errors import StickslipInputError
    from stickslip.runs.inputs import chunk_inputs
    from stickslip.runs.plants import modal_per_plant, run_plants
    from stickslip.sim import fast

    groups: dict[tuple, list[int]] = {}
    params_list = [dict(zip(names, (float(v) for v in vals))) for vals in values]
    for i, params in enumerate(params_list):
        groups.setdefault(tuple(params.get(k) for k in STRUCTURAL), []).append(i)
    inputs = chunk_inputs(scenario, names, values, scenario.duration)
    rows: list[dict | None] = [None] * len(params_list)
    rk_runs: list[tuple[int, RunSetup]] = []
    plant_jobs: list[tuple[list[int], RunSetup]] = []
    structural = any(k in names for k in STRUCTURAL)
    route = None  # of a batch with its own plant per group: "modal" (prepare each plant) or "rk"
    for members in groups.values():
        setup = setup_run(scenario, params_list[members[0]], first_index + members[0])
        if engines.fast_method(setup.plant, setup.top) == "rk":
            rk_runs += [(i, setup) for i in members]
            continue
        if structural and route is None:
            route = "modal" if modal_per_plant(setup.plant, setup.top, setup.duration) else "rk"
        if route == "rk":
            rk_runs += [(i, setup) for i in members]
            continue
        if route == "modal":
            plant_jobs.append((members, setup))
            continue
        try:
            model = fast.prepare_fast(setup.plant, setup.top, dt_out=setup.dt_out)
        except StickslipInputError:  # a closed loop the modal method cannot diagonalise accurately
            rk_runs += [(i, setup) for i in members]
            continue
        sub = inputs.rows(members)
        out = fast.batch_metrics(model, sub.law_ids, sub.law_params, sub.bp_times, sub.r_values, sub.w_values,
                                 sub.durations, z0=np.tile(setup.x0, (len(members), 1)), parallel=threads)
        _metric_rows(out, members, params_list, rows, fast)
    if plant_jobs:
        results = run_plants([(setup, inputs.rows(members)) for members, setup in plant_jobs], threads)
        for (members, setup), (out, _refusal) in zip(plant_jobs, results):
            if out is None:
                rk_runs += [(i, setup) for i in members]
            else:
                _metric_rows(out, members, params_list, rows, fast)
    if rk_runs:
        _run_rk(scenario, params_list, rk_runs, inputs, first_index, threads, rows)
    return rows  # type: ignore[return-value]


def _run_rk(scenario, params_list: list[dict], runs: list[tuple[int, RunSetup]], inputs, first_index: int,
            threads: bool, rows: list) -> None:
    """Runs on the compiled Runge–Kutta kernel (one model per structural group), rows in place."""
    from stickslip.runs.inputs import FRICTION
    from stickslip.sim import rk

    models: dict[int, object] = {}
    layouts: dict[tuple, list[tuple[int, object, RunSetup]]] = {}
    for i, setup in runs:
        key = id(setup)
        if key not in models:
            models[key] = rk.prepare_rk(setup.plant, setup.top, dt_out=setup.dt_out)
        model = models[key]
        layouts.setdefault((model.layout, setup.duration), []).append((i, model, setup))
    friction = any(k in params_list[0] for k in FRICTION) if params_list else False
    for (_, duration), group in layouts.items():
        members = [i for i, _, _ in group]
        laws = [run_law(scenario, params_list[i]) for i in members] if friction else scenario.law
        wobs = [inputs.wob(i) for i in members]
        drives = [inputs.drive(i) for i in members]
        seeds = [noise_seed(scenario, params_list[i], first_index + i) for i in members]
        z0 = np.stack([setup.x0 for _, _, setup in group])
        out, info = rk.batch_runs_rk([md for _, md, _ in group], laws, wobs, drives, duration=duration, z0=z0,
                                     parallel=threads, seeds=seeds, return_info=True)
        _metric_rows(out, members, params_list, rows, rk, fail_times=info[:, 3])
