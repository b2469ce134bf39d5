"""Batches of simulations: one scenario, many parameter overrides, one metrics row each.

Parameter names (stable; values in SI units):

=====================  ==============================================================
``wob_N``              constant weight on bit for the whole run [N] (replaces a schedule)
``wob_scale``          factor on the scenario's WOB schedule [-]
``omega_ref_rad_s``    constant reference speed of the scenario's controller [rad/s]
``torque_top_Nm``      constant open-loop top-drive torque [N·m]
``mu_static``          static friction coefficient μ_s [-]
``mu_coulomb``         Coulomb friction coefficient μ_c [-]
``gamma_b``            velocity-weakening rate γ_b [-] (Karnopp)
``inertia_scale``      factor on every inertia of the *simulated* string [-]
``stiffness_scale``    factor on every stiffness of the simulated string [-]
``damping_scale``      factor on every damper of the simulated string [-]
``delay_s``            measurement transport delay of the top drive [s] (rounded to samples)
``noise_rad_s``        standard deviation of the top-speed sensor noise [rad/s]
=====================  ==============================================================

``delay_s`` and ``noise_rad_s`` need sampled-data control: when the scenario's
``[actuator]`` has no ``sample_time``, :data:`DEFAULT_SAMPLE_TIME` is used for
those runs.  The noise seed of run ``i`` is the scenario's seed + ``i``.

The scale factors change the plant only: the scenario's controller stays
designed on the nominal string (model mismatch), as on a real rig.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable

import numpy as np

from stickslip.errors import StickslipInputError, fail
from stickslip.schedule import Schedule

PARAMETERS: dict[str, str] = {
    "wob_N": "constant weight on bit [N]",
    "wob_scale": "factor on the WOB schedule [-]",
    "omega_ref_rad_s": "constant controller reference speed [rad/s]",
    "torque_top_Nm": "constant open-loop top-drive torque [N*m]",
    "mu_static": "static friction coefficient mu_s [-]",
    "mu_coulomb": "Coulomb friction coefficient mu_c [-]",
    "gamma_b": "velocity-weakening rate gamma_b [-]",
    "inertia_scale": "factor on the simulated string's inertias [-]",
    "stiffness_scale": "factor on the simulated string's stiffnesses [-]",
    "damping_scale": "factor on the simulated string's dampers [-]",
    "delay_s": "measurement transport delay [s], rounded to whole samples",
    "noise_rad_s": "top-speed sensor noise standard deviation [rad/s]",
}

#: Controller period used for delay/noise overrides when the scenario gives none [s].
DEFAULT_SAMPLE_TIME = 0.01

#: Parameters that may be zero.
ZERO_OK = ("gamma_b", "delay_s", "noise_rad_s")

#: Metric columns of every batch row.
METRICS = (
    "peak_bit_rad_s",
    "ssi",
    "stick_fraction",
    "n_stick_events",
    "settling_time_s",
    "peak_torque_top_Nm",
)

ENGINES = ("reference", "fast")

#: A bit speed beyond this [rad/s] means the run diverged.
DIVERGED = 1e6


@dataclass
class RunSetup:
    """Everything one simulation needs, overrides applied (SI units)."""

    plant: Any
    law: Any
    wob: Schedule
    top: Any
    x0: np.ndarray
    duration: float
    dt_out: float
    rtol: float
    atol: float


def check_overrides(overrides: dict[str, Iterable[float]]) -> tuple[dict[str, np.ndarray], int]:
    """Validate override names and lengths.

    Parameters
    ----------
    overrides : dict
        Parameter name → sequence of values, all of equal length.

    Returns
    -------
    (dict of ndarray, int)
        Float arrays and the number of runs.
    """
    if not isinstance(overrides, dict) or not overrides:
        raise fail("overrides", "needs at least one parameter (name -> list of values)", overrides)
    arrays: dict[str, np.ndarray] = {}
    for name, values in overrides.items():
        if name not in PARAMETERS:
            raise fail(f"overrides.{name}", f"unknown parameter (known: {', '.join(PARAMETERS)})", name)
        try:
            arr = np.asarray(values, dtype=float).ravel()
        except (TypeError, ValueError):
            raise fail(f"overrides.{name}", "must be a list of numbers", values) from None
        if not np.all(np.isfinite(arr)):
            raise fail(f"overrides.{name}", "values must be finite", arr[~np.isfinite(arr)][:3].tolist())
        if name in ZERO_OK and np.any(arr < 0):
            raise fail(f"overrides.{name}", "values must be >= 0", arr[arr < 0][:3].tolist())
        if name not in ZERO_OK and np.any(arr <= 0):
            raise fail(f"overrides.{name}", "values must be > 0", arr[arr <= 0][:3].tolist())
        arrays[name] = arr
    sizes = {k: v.size for k, v in arrays.items()}
    if len(set(sizes.values())) != 1:
        raise fail("overrides", "all parameters need the same number of values", sizes)
    return arrays, next(iter(sizes.values()))


def _actuated(scenario, params: dict[str, float], run_index: int):
    """The scenario's actuator wrapper, with delay/noise overrides applied."""
    if "delay_s" not in params and "noise_rad_s" not in params:
        return scenario.wrap_actuator
    act = scenario.spec.actuator
    ts = act.sample_time or DEFAULT_SAMPLE_TIME
    update = {"sample_time": ts, "seed": act.seed + run_index}
    if "delay_s" in params:
        update["delay"] = round(params["delay_s"] / ts) * ts
    if "noise_rad_s" in params:
        update["noise_std"] = params["noise_rad_s"]
    from dataclasses import replace as dc_replace

    spec = scenario.spec.model_copy(update={"actuator": act.model_copy(update=update)})
    return dc_replace(scenario, spec=spec).wrap_actuator


def setup_run(scenario, params: dict[str, float], run_index: int = 0) -> RunSetup:
    """Apply one set of overrides to a scenario.

    Parameters
    ----------
    scenario : Scenario
    params : dict
        Parameter name → value (see :data:`PARAMETERS`).
    run_index : int
        Index of the run in its batch (noise seed offset).
    """
    from stickslip.control.factory import build_controller
    from stickslip.model.statespace import plant
    from stickslip.sim.inputs import TorqueSchedule

    spec = scenario.spec
    law, wob = run_law(scenario, params), run_wob(scenario, params)
    nominal = scenario.plant()
    string = scenario.simulated_string().scaled(
        inertia=params.get("inertia_scale", 1.0),
        stiffness=params.get("stiffness_scale", 1.0),
        damping=params.get("damping_scale", 1.0),
    )
    if spec.controller is not None:
        if "torque_top_Nm" in params:
            raise fail("overrides.torque_top_Nm", "is for open-loop scenarios; this one has a [controller]", scenario.name)
        ctrl_spec = dict(spec.controller)
        if "omega_ref_rad_s" in params:
            ctrl_spec["reference"] = float(params["omega_ref_rad_s"])
        top = _actuated(scenario, params, run_index)(build_controller(ctrl_spec, nominal, source=scenario.source))
    else:
        if "omega_ref_rad_s" in params:
            raise fail("overrides.omega_ref_rad_s", "needs a scenario with a [controller]", scenario.name)
        top = _actuated(scenario, params, run_index)(TorqueSchedule(run_drive(scenario, params)))
    sim = spec.simulation
    return RunSetup(
        plant=plant(string),
        law=law,
        wob=wob,
        top=top,
        x0=scenario.initial_state(),
        duration=scenario.overrides.get("duration", sim.duration),
        dt_out=scenario.overrides.get("dt_out", sim.dt_out),
        rtol=sim.rtol,
        atol=sim.atol,
    )


def run_law(scenario, params: dict[str, float]):
    """The bit-rock law of one run (friction overrides applied)."""
    law = scenario.law
    changes = {}
    for key, field in (("mu_static", "mu_s"), ("mu_coulomb", "mu_c"), ("gamma_b", "gamma_b")):
        if key in params:
            if not hasattr(law, field):
                raise fail(f"overrides.{key}", f"law '{law.to_dict()['law']}' has no parameter {field}", params[key])
            changes[field] = float(params[key])
    return replace(law, **changes) if changes else law


def run_wob(scenario, params: dict[str, float]) -> Schedule:
    """The WOB schedule of one run [N]."""
    wob = scenario.wob
    if "wob_N" in params:
        wob = Schedule.constant(params["wob_N"])
    if "wob_scale" in params:
        wob = Schedule(wob.times, tuple(v * params["wob_scale"] for v in wob.values))
    return wob


def run_drive(scenario, params: dict[str, float]) -> Schedule:
    """What drives the top in one run: the reference speed [rad/s] of the controller, or the open-loop torque [N·m]."""
    spec = scenario.spec
    if spec.controller is not None:
        if "omega_ref_rad_s" in params:
            return Schedule.constant(params["omega_ref_rad_s"])
        from stickslip.scenario import _schedule

        return _schedule("speed").func(spec.controller["reference"])
    if "torque_top_Nm" in params:
        return Schedule.constant(params["torque_top_Nm"])
    return spec.top_drive.torque


#: Parameters that change the simulated plant or the controller (a new compiled model per value).
STRUCTURAL = ("inertia_scale", "stiffness_scale", "damping_scale", "delay_s", "noise_rad_s")


def run_setup(setup: RunSetup, engine: str = "reference"):
    """Simulate one :class:`RunSetup` with the chosen engine."""
    if engine == "fast":
        from stickslip.sim.fast import simulate_fast

        return simulate_fast(setup.plant, setup.law, setup.wob, setup.top, setup.duration, setup.dt_out, setup.x0)
    from stickslip.sim.hybrid import simulate_hybrid

    return simulate_hybrid(
        setup.plant, setup.law, setup.wob, setup.top, setup.duration, setup.dt_out, setup.x0,
        rtol=setup.rtol, atol=setup.atol,
    )


def result_metrics(result) -> dict[str, float]:
    """The batch metrics of one result (SSI and stick fraction over the second half)."""
    from stickslip.analysis.metrics import stick_slip_metrics
    from stickslip.analysis.tracking import settling_time, step_times

    m = stick_slip_metrics(result)
    settle = float("nan")
    if "omega_ref_rad_s" in result.columns:
        steps = step_times(result)
        settle = settling_time(result, 0.02, (0.0, steps[0] if steps else result.duration + 1.0))
    return {
        "peak_bit_rad_s": float(m["peak_bit_rad_s"]),
        "ssi": float(m["ssi"]),
        "stick_fraction": float(m["stick_fraction"]),
        "n_stick_events": int(m["n_stick_events"]),
        "settling_time_s": float(settle),
        "peak_torque_top_Nm": float(np.max(np.abs(result.torque_top))),
    }


def run_chunk(scenario, names: list[str], values: np.ndarray, engine: str, timeseries: bool = False,
              first_index: int = 0, threads: bool = False) -> list[dict]:
    """Run the rows of one chunk; a failing run gives a row with ``status`` = its error.

    Parameters
    ----------
    scenario : Scenario
    names : list of str
        Override names (columns of ``values``).
    values : ndarray, shape (rows, len(names))
    engine : str
    timeseries : bool
        Also return ``t_s``, ``omega_top_rad_s``, ``omega_bit_rad_s`` arrays per row.
    first_index : int
        Batch index of the chunk's first row.
    threads : bool
        Fast engine: spread the chunk's runs over all cores with numba threads.
    """
    if engine == "fast" and not timeseries:
        return _run_chunk_fast(scenario, names, np.atleast_2d(values), first_index, threads)
    rows = []
    for offset, vals in enumerate(np.atleast_2d(values)):
        params = dict(zip(names, (float(v) for v in vals)))
        row: dict[str, object] = dict(params)
        try:
            res = run_setup(setup_run(scenario, params, first_index + offset), engine)
            row.update(result_metrics(res))
            row["status"] = "ok"
            if timeseries:
                row["timeseries"] = {k: res.columns[k] for k in ("t_s", "omega_top_rad_s", "omega_bit_rad_s")}
        except StickslipInputError:
            raise
        except Exception as err:  # a run that fails numerically is reported, the batch goes on
            row.update({k: math.nan for k in METRICS})
            row["status"] = f"error: {type(err).__name__}: {err}"
        rows.append(row)
    return rows


def _noise_seed(scenario, params: dict[str, float], run_index: int) -> int:
    """The sensor-noise seed of one run, as :func:`_actuated` sets it."""
    seed = int(scenario.spec.actuator.seed)
    return seed + run_index if ("delay_s" in params or "noise_rad_s" in params) else seed


def _metric_rows(out: np.ndarray, members: list[int], params_list: list[dict], rows: list,
                 diverged_status: int | None = None) -> None:
    """Rows of ``members`` from kernel metrics (columns of ``fast.METRIC_NAMES``), in place."""
    from stickslip.sim.fast import METRIC_NAMES

    col = {name: j for j, name in enumerate(METRIC_NAMES)}
    col["settling_time_s"] = col["settling_time_2pct_s"]
    for k, i in enumerate(members):
        row: dict[str, object] = dict(params_list[i])
        status = int(out[k, col["status"]])
        vals = {key: float(out[k, col[key]]) for key in METRICS}
        finite = all(math.isfinite(vals[key]) for key in ("peak_bit_rad_s", "peak_torque_top_Nm"))
        if status == diverged_status or (status == 0 and (not finite or abs(vals["peak_bit_rad_s"]) > DIVERGED)):
            row.update({key: math.nan for key in METRICS})
            row["status"] = "error: the simulation diverged (unstable closed loop)"
        elif status != 0:
            row.update({key: math.nan for key in METRICS})
            row["status"] = f"error: fast engine status {status}; rerun with engine='reference'"
        else:
            row.update(vals)
            row["n_stick_events"] = int(vals["n_stick_events"])
            row["status"] = "ok"
        rows[i] = row


def _run_chunk_fast(scenario, names: list[str], values: np.ndarray, first_index: int, threads: bool) -> list[dict]:
    """The compiled batch kernels: one prepared model per structural group, many runs each.

    Top drives the modal kernel refuses (sliding-mode control, a realistic
    top drive) run on the compiled Runge–Kutta kernel; its runs of all groups
    share one call per state layout.  So do batches that change the plant
    (any :data:`STRUCTURAL` parameter): the modal kernel would diagonalise
    and tabulate a new closed loop per distinct plant (≈ 2.5 ms each, one
    call per plant), while the Runge–Kutta kernel needs no preparation and
    runs them all in one parallel call (1 000 cases with their own plant
    scales: 1.1 s against 4.2 s, metrics within 2e-7).
    """
    from stickslip.sim.fast import batch_runs, prepare_fast

    groups: dict[tuple, list[int]] = {}
    params_list = [dict(zip(names, (float(v) for v in vals))) for vals in values]
    for i, params in enumerate(params_list):
        groups.setdefault(tuple(params.get(k) for k in STRUCTURAL), []).append(i)
    rows: list[dict | None] = [None] * len(params_list)
    rk_runs: list[tuple[int, RunSetup]] = []
    per_plant = any(k in names for k in STRUCTURAL)
    for members in groups.values():
        setup = setup_run(scenario, params_list[members[0]], first_index + members[0])
        if per_plant:
            rk_runs += [(i, setup) for i in members]
            continue
        try:
            model = prepare_fast(setup.plant, setup.top, dt_out=setup.dt_out)
        except StickslipInputError:
            rk_runs += [(i, setup) for i in members]
            continue
        laws = [run_law(scenario, params_list[i]) for i in members]
        wobs = [run_wob(scenario, params_list[i]) for i in members]
        drives = [run_drive(scenario, params_list[i]) for i in members]
        z0 = np.tile(setup.x0, (len(members), 1))
        out = batch_runs(model, laws, wobs, drives, duration=setup.duration, z0=z0, parallel=threads)
        _metric_rows(out, members, params_list, rows)
    if rk_runs:
        _run_rk(scenario, params_list, rk_runs, first_index, threads, rows)
    return rows  # type: ignore[return-value]


def _run_rk(scenario, params_list: list[dict], runs: list[tuple[int, RunSetup]], first_index: int, threads: bool,
            rows: list) -> None:
    """Runs on the compiled Runge–Kutta kernel (one model per structural group), rows in place."""
    from stickslip.sim.rk import ST_DIVERGED, batch_runs_rk, prepare_rk

    models: dict[int, object] = {}
    layouts: dict[tuple, list[tuple[int, object, RunSetup]]] = {}
    for i, setup in runs:
        key = id(setup)
        if key not in models:
            models[key] = prepare_rk(setup.plant, setup.top, dt_out=setup.dt_out)
        model = models[key]
        layouts.setdefault((model.layout, setup.duration), []).append((i, model, setup))
    for (_, duration), group in layouts.items():
        members = [i for i, _, _ in group]
        laws = [run_law(scenario, params_list[i]) for i in members]
        wobs = [run_wob(scenario, params_list[i]) for i in members]
        drives = [run_drive(scenario, params_list[i]) for i in members]
        seeds = [_noise_seed(scenario, params_list[i], first_index + i) for i in members]
        z0 = np.stack([setup.x0 for _, _, setup in group])
        out = batch_runs_rk([md for _, md, _ in group], laws, wobs, drives, duration=duration, z0=z0,
                            parallel=threads, seeds=seeds)
        _metric_rows(out, members, params_list, rows, diverged_status=ST_DIVERGED)


def chunks_of(n: int, size: int) -> list[tuple[int, int]]:
    """``[(start, stop), …]`` covering ``range(n)`` in pieces of ``size``."""
    return [(i, min(i + size, n)) for i in range(0, n, size)]


def execute(
    scenario,
    names: list[str],
    table: np.ndarray,
    engine: str = "fast",
    executor: str = "local",
    scheduler: str | None = None,
    chunk_size: int | None = None,
    workers: int | None = None,
    timeseries: bool = False,
    on_chunk: Callable[[int, list[dict]], None] | None = None,
    skip: set[int] | None = None,
) -> dict[int, list[dict]]:
    """Run chunks of a parameter table on the chosen executor.

    Parameters
    ----------
    scenario : Scenario
    names : list of str
        Parameter names.
    table : ndarray, shape (N, len(names))
    engine : {"reference", "fast"}
    executor : {"local", "dask"}
        ``local``: a process pool on all cores; ``dask``: a dask.distributed
        cluster (``scheduler`` address, or a LocalCluster when None).
    scheduler : str, optional
        Dask scheduler address (``tcp://host:8786``).
    chunk_size : int, optional
        Rows per task (default: N / (8 · workers), at least 1).
    workers : int, optional
        Local processes (default: all cores).
    timeseries : bool
        Keep the time series of each run.
    on_chunk : callable, optional
        ``on_chunk(index, rows)`` as each chunk finishes (for streaming writes).
    skip : set of int, optional
        Chunk indices already done (a restarted sweep).

    Returns
    -------
    dict
        Chunk index → rows of the chunks run now.
    """
    if engine not in ENGINES:
        raise fail("engine", f"must be one of {', '.join(ENGINES)}", engine)
    if executor not in ("local", "dask"):
        raise fail("executor", "must be 'local' or 'dask'", executor)
    n = table.shape[0]
    workers = workers or os.cpu_count() or 1
    # The compiled engine runs a local batch in this process on numba threads (no process pool).
    in_process_threads = engine == "fast" and executor == "local" and not timeseries
    if in_process_threads:
        chunk_size = chunk_size or max(1, min(n, 5000))
    chunk_size = chunk_size or max(1, math.ceil(n / (8 * workers)))
    pieces = [(i, s) for i, s in enumerate(chunks_of(n, chunk_size)) if not skip or i not in skip]
    done: dict[int, list[dict]] = {}

    def finish(index: int, rows: list[dict]) -> None:
        done[index] = rows
        if on_chunk:
            on_chunk(index, rows)

    if not pieces:
        return done
    if executor == "dask":
        _execute_dask(scenario, names, table, engine, scheduler, pieces, timeseries, finish)
        return done
    if in_process_threads or workers == 1 or len(pieces) == 1:
        threads = in_process_threads and workers > 1
        for index, (a, b) in pieces:
            finish(index, run_chunk(scenario, names, table[a:b], engine, timeseries, a, threads))
        return done
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
        futures = {pool.submit(run_chunk, scenario, names, table[a:b], engine, timeseries, a): index
                   for index, (a, b) in pieces}
        from concurrent.futures import as_completed

        for fut in as_completed(futures):
            finish(futures[fut], fut.result())
    return done


def _execute_dask(scenario, names, table, engine, scheduler, pieces, timeseries, finish) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - depends on the installed extras
        raise fail("executor", "dask needs the optional extra: pip install 'stickslip[dask]'", "dask") from None
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=min(2, os.cpu_count() or 1), threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=10)
        except OSError as err:
            raise fail("scheduler", f"cannot reach the dask scheduler ({err})", scheduler) from None
    try:
        scen = client.scatter(scenario, broadcast=True)
        futures = {client.submit(run_chunk, scen, names, table[a:b], engine, timeseries, a, pure=False): index
                   for index, (a, b) in pieces}
        for fut in as_completed(list(futures)):
            finish(futures[fut], fut.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def simulate_batch(
    scenario,
    overrides: dict[str, Iterable[float]],
    engine: str = "fast",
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
        Base scenario (from :func:`stickslip.load_scenario`).
    overrides : dict
        Parameter name (see :data:`PARAMETERS`) → equal-length arrays.
    engine : {"fast", "reference"}
    executor : {"local", "dask"}
    scheduler : str, optional
        Dask scheduler address; a LocalCluster when None.
    chunk_size, workers : int, optional
        Rows per task, local processes.
    timeseries : bool
        Add a ``timeseries`` column (dict of arrays) to every row.

    Returns
    -------
    pandas.DataFrame
        One row per scenario, in input order: the override columns, the
        :data:`METRICS` columns and ``status``.
    """
    import pandas as pd

    arrays, n = check_overrides(overrides)
    names = list(arrays)
    table = np.column_stack([arrays[k] for k in names])
    setup_run(scenario, dict(zip(names, table[0])))  # refuse bad combinations before starting workers
    done = execute(scenario, names, table, engine, executor, scheduler, chunk_size, workers, timeseries)
    rows = [row for index in sorted(done) for row in done[index]]
    return pd.DataFrame(rows, columns=[*names, *METRICS, "status", *(["timeseries"] if timeseries else [])])
