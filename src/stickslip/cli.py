"""Command-line interface: thin — parse, call the library, print/write.

Every bad input (scenario, flag, file) ends with one line on stderr naming the
field and value, exit code 2, no traceback and nothing written.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
import click

from stickslip.errors import SimulationError, StickslipInputError
from stickslip.report.outdir import OutFolder, StagedFolder, default_folder
from stickslip.units import to_si



class Interrupted(Exception):
    """Ctrl-C during a command (kept out of click's own handling, which prints two lines)."""


class _Group(click.Group):
    def invoke(self, ctx):  # noqa: D102 - click API
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as err:
            raise Interrupted(str(err) or "interrupted") from None


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="stickslip")
def app() -> None:
    """stickslip: torsional stick-slip of drillstrings — simulate, analyse, control, reproduce the paper."""


SCENARIO = click.argument("scenario", type=click.Path(path_type=Path, dir_okay=False))


def OUT(help_text: str = "Output folder."):  # noqa: N802 - decorator factory
    return click.option("--out", type=OutFolder(), default=None, help=help_text)


FORCE = click.option("--force", is_flag=True, help="Replace another command's results in --out.")


UNITS = click.option("--units", "units", type=click.Choice(["si", "field"]), default=None,
                     help="Units of CSV columns, summaries and figures: si (default) or field (rpm, kft·lbf, klbf, ft, Hz).")


SORT_TIME = click.option("--sort-time", "sort_time", is_flag=True,
                         help="Sort CSV rows that are out of time order instead of refusing the log.")


def _say(text: str) -> None:
    print(text, flush=True)


def _time_flag(value: str | None, flag: str) -> float | None:
    if value is None:
        return None
    seconds = to_si(value, "time", flag)
    if seconds <= 0:
        raise StickslipInputError(f"{flag}: must be > 0, got {value!r}")
    return seconds


def _check_grid(sc, d: float | None, dt: float | None, duration: str | None, dt_out: str | None) -> None:
    """Refuse a flag that makes the output grid impossible (named after the flag given)."""
    from stickslip.ranges import check
    from stickslip.scenario import MAX_OUTPUT_POINTS

    total = sc.duration if d is None else d
    step = sc.dt_out if dt is None else dt
    if dt is not None and step > total:
        raise StickslipInputError(f"--dt-out: must not be longer than the duration ({total:g} s), got {dt_out!r}")
    if d is not None and step > total:
        raise StickslipInputError(f"--duration: must not be shorter than dt_out ({step:g} s), got {duration!r}")
    if total / step > MAX_OUTPUT_POINTS:
        flag, text = ("--duration", duration) if d is not None else ("--dt-out", dt_out)
        raise StickslipInputError(
            f"{flag}: asks for more than {MAX_OUTPUT_POINTS} output points "
            f"({total:g} s / {step:g} s), got {text!r}"
        )
    if d is not None:
        check("simulation.duration", d, "--duration")
    if dt is not None:
        check("simulation.dt_out", dt, "--dt-out")


@app.command()
@SCENARIO
@OUT("Output folder (default out/<scenario name>).")
@click.option("--duration", default=None, help="Override the duration [s] (or a quantity: '2 min').")
@click.option("--dt-out", "dt_out", default=None, help="Output grid step [s] (default 0.01).")
@click.option("--engine", type=click.Choice(["reference", "fast", "contact"]), default=None,
              help="Engine (default: the scenario's simulation.engine, 'reference'; 'contact' for a [well]).")
@click.option("--units", "units", type=click.Choice(["si", "field"]), default=None,
              help="Units of timeseries.csv, summary.json and the figure: si (default) or field (rpm, kft·lbf, klbf).")
@FORCE
@click.option("--quiet", is_flag=True, help="No progress bar (shown for reference-engine runs on a terminal).")
def simulate(scenario: Path, out: Path | None, duration: str | None, dt_out: str | None, engine: str | None,
             units: str | None, force: bool, quiet: bool) -> None:
    """Simulate a scenario: timeseries.csv, events.csv, summary.json and a figure in --out."""
    from stickslip.api import default_engine, load_scenario
    from stickslip.api import simulate as run
    from stickslip.analysis.metrics import stick_slip_metrics
    from stickslip.analysis.plausibility import check as plausibility

    sc = load_scenario(scenario)
    d = _time_flag(duration, "--duration")
    dt = _time_flag(dt_out, "--dt-out")
    _check_grid(sc, d, dt, duration, dt_out)
    out = out or default_folder(sc.name)
    sc = sc.with_overrides(duration=d, dt_out=dt)
    with StagedFolder(out, "simulate", force) as tmp:
        tic = time.perf_counter()
        bar = not quiet and sys.stderr.isatty() and (engine or default_engine(sc)) == "reference"
        with _progress(sc.duration if d is None else d, bar):
            result = run(sc, engine=engine, duration=d, dt_out=dt)
        elapsed = time.perf_counter() - tic
        warnings = plausibility(sc, result)
        units = units or _scenario_units(sc)
        _write_run_units(result, sc, tmp, units, {"wall_time_s": elapsed, "warnings": warnings})
        if hasattr(result, "node_omega"):  # the contact engine: the speed of every node along the well
            from stickslip.well.figures import node_speed_figure

            node_speed_figure(result, tmp / "node_speeds", units)
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    m = stick_slip_metrics(result)
    period = m["period_s"]
    cycle = f"last period {period:.3f} s" if period == period else "no stick-slip cycle"
    _say(
        f"{sc.name}: {result.duration:g} s simulated in {elapsed:.2f} s ({result.meta.get('engine')} engine) — "
        f"{m['n_stick_events']} stick events, peak bit speed {_speed_text(m['peak_bit_rad_s'], units)}, "
        f"{cycle} -> {out}/"
    )


def _progress(duration: float, enabled: bool):
    """The reference engine's progress bar, or nothing (the fast path does not import that engine)."""
    if not enabled:
        import contextlib

        return contextlib.nullcontext()
    from stickslip.sim.hybrid import show_progress

    return show_progress(duration, enabled=True)


def _speed_text(value: float, units: str | None) -> str:
    """A speed for the console: '14.748 rad/s' or '140.8 rpm'."""
    from stickslip.display import factor

    return f"{value * factor('speed'):.1f} rpm" if units == "field" else f"{value:.3f} rad/s"


def _write_run_units(result, sc, out: Path, units: str | None, extra: dict) -> None:
    """The run's files in SI or field units (``--units``)."""
    from stickslip.display import check_units
    from stickslip.report.display_outputs import write_run_in_units

    write_run_in_units(result, sc, out, check_units(units), extra=extra)


def _scenario_units(sc) -> str:
    """The scenario's ``[output] units`` (``"si"`` unless the file says ``"field"``)."""
    return sc.spec.output.units


@app.command()
@SCENARIO
@click.option("--json", "as_json", is_flag=True, help="Print JSON only.")
@click.option("--local-damping/--no-local-damping", default=True, show_default=True,
              help="Include local damping C1 in the damped modes.")
@click.option("--units", "units", type=click.Choice(["si", "field"]), default=None,
              help="JSON in rad/s (si, default) or Hz (field); the table always shows both and the period.")
def modes(scenario: Path, as_json: bool, local_damping: bool, units: str | None) -> None:
    """Natural frequencies (rad/s, Hz, period), damped frequencies and damping ratios (rigid mode excluded)."""
    from stickslip.analysis.modes import mode_table
    from stickslip.analysis.modes import modes as compute
    from stickslip.display import check_units, convert_summary

    sc = load_scenario_cli(scenario)
    units = units or _scenario_units(sc)
    res = compute(sc.string, local_damping=local_damping)
    if as_json:
        data = res.to_dict()
        if check_units(units) == "field":
            data = convert_summary(data, "field")
        _say(json.dumps(data))
        return
    _say(f"{sc.name}: n = {sc.string.n} elements, {res.natural_frequencies.size} elastic modes")
    for line in mode_table(res):
        _say(line)


@app.command()
@SCENARIO
@OUT("Output folder (default out/<scenario name>-bode).")
@click.option("--local-damping/--no-local-damping", default=False, show_default=True,
              help="Keep local damping C1 (the paper's Fig. 2 drops it).")
@click.option("--units", "units", type=click.Choice(["si", "field"]), default=None,
              help="Frequency axis of the figures in rad/s (si, default) or Hz (field); the CSV stays in rad/s.")
@FORCE
def bode(scenario: Path, out: Path | None, local_damping: bool, units: str | None, force: bool) -> None:
    """Frequency responses T_b -> omega_b and T_r -> omega_r: CSV and figures in --out."""
    import numpy as np

    from stickslip.analysis.frequency import PATHS, frequency_response
    from stickslip.model.statespace import plant
    from stickslip.report.figures import bode_figure, save

    sc = load_scenario_cli(scenario)
    units = units or _scenario_units(sc)
    out = out or default_folder(sc.name, "-bode")
    with StagedFolder(out, "bode", force) as tmp:
        p = plant(sc.string, local_damping=local_damping)
        responses = {path: frequency_response(p, path) for path in PATHS}
        for path, resp in responses.items():
            data = np.column_stack([resp.omega, resp.magnitude, resp.magnitude_db, resp.phase_deg])
            np.savetxt(tmp / f"bode_{path}.csv", data, delimiter=",", comments="", fmt="%.10g",
                       header="omega_rad_s,magnitude_rad_s_per_Nm,magnitude_dB,phase_deg")
            save(bode_figure(resp, title=_bode_title(sc, path), units=units or "si"), tmp / f"bode_{path}.png")
    tb = responses["Tb_to_omega_bit"]
    _say(f"{sc.name}: T_b -> omega_b resonance at {tb.peak_omega:.4f} rad/s -> {out}/")


def _bode_title(sc, path: str) -> str:
    """'bit torque → bit speed' / 'top torque → top speed', with the scenario's description."""
    from stickslip.report.figures import scenario_title

    what = {"Tb_to_omega_bit": "bit torque T_b → bit speed ω_b", "Tr_to_omega_top": "top torque T_r → top speed ω_r"}
    return f"{what.get(path, path)}: {scenario_title(sc)}"


@app.command()
@SCENARIO
@click.option("--json", "as_json", is_flag=True, help="Print JSON only.")
@click.option("--type", "types", multiple=True, metavar="TYPE",
              help="Design this controller type with its defaults for the scenario's string (repeatable).")
@click.option("--all", "all_types", is_flag=True, help="Every controller type that has defaults.")
def design(scenario: Path, as_json: bool, types: tuple[str, ...], all_types: bool) -> None:
    """Controller gains and poles: K_S, K_R, L, closed-loop and observer poles; PI gains and the impedance used."""
    from stickslip.control.designs import DEFAULT_TYPES, check_types, design_all, format_designs, summary_of
    from stickslip.control.factory import controller_types

    sc = load_scenario_cli(scenario)
    own = sc.spec.controller
    if types or all_types:
        chosen = check_types([*types, *(DEFAULT_TYPES if all_types else ())], controller_types())
        rows = design_all(sc.plant(), chosen, own, sc.source)
        _say(json.dumps(rows) if as_json else format_designs(sc.name, rows))
        return
    if own is None:
        raise StickslipInputError(
            f"{sc.source}: controller: missing value (design needs a [controller] table, or --type TYPE / --all)"
        )
    info = summary_of(sc.top_drive())
    _say(json.dumps(info) if as_json else format_designs(sc.name, [{"type": own.get("type"), "from": "scenario",
                                                                     "gains": info}]))


@app.command()
@click.option("--out", type=OutFolder(), default=Path("reproduction"), show_default=True,
              help="Output folder.")
@click.option("--quiet", is_flag=True, help="No progress display.")
@FORCE
def reproduce(out: Path, quiet: bool, force: bool) -> None:
    """Run the paper's experiments; write figures, report.md and reproduction.json."""
    from stickslip.report.reproduce import reproduce as run

    with StagedFolder(out, "reproduce", force) as tmp:
        report = run(tmp, progress=not quiet)
    _say(
        f"reproduction: {report['n_rows']} quantities — {report['n_ok']} ok, "
        f"{report['n_not_reproducible']} not reproducible (explained), {report['n_differs']} differ; "
        f"{len(report['figures'])} figures in {report['elapsed_s']:.1f} s -> {out / 'report.md'}"
    )


@app.command()
@click.argument("sweep_file", metavar="SWEEP.toml", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--out", type=OutFolder(), required=True, help="Output folder (resumes if it holds this sweep).")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True)
@click.option("--scheduler", default=None, help="Dask scheduler address (default: a local cluster).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Local processes (default: all cores).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@FORCE
def sweep(sweep_file: Path, out: Path, executor: str, scheduler: str | None, workers: int | None, quiet: bool,
          force: bool) -> None:
    """Grid or Monte-Carlo sweep -> partitioned Parquet with a manifest (resumable)."""
    from stickslip.study import Sweep, run_sweep

    spec = Sweep(sweep_file)
    try:
        manifest = run_sweep(spec, out, executor=executor, scheduler=scheduler, progress=not quiet, workers=workers,
                             force=force)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(
            f"interrupted: finished chunks are kept in {out}/results; run the same command again to resume"
        ) from None
    _say(
        f"sweep {spec.scenario.name}: {manifest['n_rows']} runs in {manifest['n_chunks']} chunks "
        f"({manifest.get('elapsed_s', 0):.1f} s) -> {out}/results/*.parquet"
    )


@app.command(name="map")
@click.argument("map_file", metavar="MAP.toml", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--out", type=OutFolder(), default=None, help="Output folder (default out/<map name>).")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True)
@click.option("--scheduler", default=None, help="Dask scheduler address (default: a local cluster).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Local processes (default: all cores).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@UNITS
@FORCE
def stick_slip_map(map_file: Path, out: Path | None, executor: str, scheduler: str | None, workers: int | None,
                   quiet: bool, units: str | None, force: bool) -> None:
    """Stick-slip map: a metric over a 2-parameter grid, one panel per controller -> PNG + Parquet."""
    from stickslip.analysis.maps import MapStudy, run_map
    from stickslip.study import check_scheduler

    study = MapStudy(map_file)
    check_scheduler(executor, scheduler)
    out = out or default_folder(study.name)
    with StagedFolder(out, "map", force) as tmp:
        tic = time.perf_counter()
        df = run_map(study, executor=executor, scheduler=scheduler, workers=workers, progress=not quiet)
        df.to_parquet(tmp / "map.parquet", index=False)
        _save_map_figure(study, df, tmp, units)
    _say(f"map {study.name}: {len(df)} runs in {time.perf_counter() - tic:.1f} s -> {out}/map.png, map.parquet")


def _save_map_figure(study, df, out: Path, units: str | None) -> None:
    """map.png (and .svg) with labelled axes in SI or field units, panels titled by scenario description."""
    from stickslip.analysis.maps import map_figure
    from stickslip.display import check_units
    from stickslip.report.figures import save, scenario_title

    (xn, _), (yn, _) = study.axes["x"], study.axes["y"]
    titles = {sc.name: scenario_title(sc) for sc in study.scenarios}
    fig = map_figure(df, xn, yn, study.metric, title=study.description or study.name, units=check_units(units),
                     panel_titles=titles)
    save(fig, out / "map.png")


@app.command()
@click.argument("study_file", metavar="STUDY.toml", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--out", type=OutFolder(), default=None, help="Output folder (default out/<study name>).")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True)
@click.option("--scheduler", default=None, help="Dask scheduler address (default: a local cluster).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Local processes (default: all cores).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@FORCE
def robustness(study_file: Path, out: Path | None, executor: str, scheduler: str | None, workers: int | None,
               quiet: bool, force: bool) -> None:
    """Monte-Carlo robustness of every controller: suppression fraction, metric distributions, plots."""
    from stickslip.analysis.robustness import RobustnessStudy, markdown_table, robustness_figure, run_study, summarise
    from stickslip.study import check_scheduler
    from stickslip.report.figures import save
    from stickslip.report.outputs import write_json

    study = RobustnessStudy(study_file)
    check_scheduler(executor, scheduler)
    out = out or default_folder(study.name)
    with StagedFolder(out, "robustness", force) as tmp:
        tic = time.perf_counter()
        df = run_study(study, executor=executor, scheduler=scheduler, workers=workers, progress=not quiet)
        elapsed = time.perf_counter() - tic
        summary = summarise(df, study.threshold)
        df.to_parquet(tmp / "robustness.parquet", index=False)
        write_json(tmp / "summary.json", {"study": study.name, "cases": int(study.table.shape[0]),
                                          "parameters": study.names, "elapsed_s": elapsed, "controllers": summary})
        table = markdown_table(summary)
        (tmp / "robustness.md").write_text(f"# {study.name}\n\n{table}\n\n![robustness](robustness.png)\n")
        save(robustness_figure(df, study.threshold, title=study.name), tmp / "robustness.png")
    best = summary[0]
    _say(
        f"robustness {study.name}: {len(df)} runs in {elapsed:.1f} s; best: {best['controller']} "
        f"({100 * best['suppressed_fraction']:.0f} % suppressed) -> {out}/robustness.md"
    )


@app.command()
@click.argument("data", metavar="LOG", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--model", "model", type=click.Path(path_type=Path, dir_okay=False), required=True,
              help="Scenario TOML with the drillstring, bit-rock law and WOB.")
@click.option("--out", type=OutFolder(), required=True, help="Output folder.")
@FORCE
@click.option("--method", default=None, help="hybrid (default), hybrid-fixed, paper, kalman, augmented.")
@click.option("--time-col", default=None, help="Time column (default t_s, else by mnemonic: TIME, ETIM, DATETIME…).")
@click.option("--time-unit", default=None, help="Unit of the time column (default s).")
@click.option("--speed-col", default=None, help="Top-drive speed column (default omega_top_rad_s, else RPM, TD_RPM, SRPM…).")
@click.option("--speed-unit", default=None, help="Unit of the speed column, e.g. rpm.")
@click.option("--torque-col", default=None, help="Top-drive torque column (default torque_top_Nm, else TQ, STOR, TORQUE…).")
@click.option("--torque-unit", default=None, help="Unit of the torque column, e.g. kN*m.")
@click.option("--wob-col", default=None, help="WOB column (default wob_N, else WOB, SWOB…; optional in the file).")
@click.option("--wob-unit", default=None, help="Unit of the WOB column, e.g. klbf.")
@click.option("--set", "set_", multiple=True, metavar="KEY=VALUE", help="Estimator setting (repeatable).")
@UNITS
@SORT_TIME
def estimate(data: Path, model: Path, out: Path, method: str | None, force: bool, units: str | None, **cols) -> None:
    """Estimate the bit speed from a surface log: estimate.csv, summary.json, estimate.png in --out."""
    from stickslip.display import check_units
    from stickslip.estimation.command import format_summary, parse_set, run_estimate

    settings = parse_set(cols.pop("set_"))
    with StagedFolder(out, "estimate", force) as tmp:
        summary = run_estimate(data, model, tmp, method=method, settings=settings, units=check_units(units), **cols)
    for warning in summary.get("warnings") or []:
        print(f"warning: {warning}", file=sys.stderr)
    _say(format_summary(summary, out))


@app.command(name="torque-drag")
@SCENARIO
@OUT("Output folder (default out/<scenario name>-torque-drag).")
@click.option("--units", type=click.Choice(["si", "field"]), default="si", show_default=True,
              help="Units of the CSV and the plot (field: ft, klbf, lbf/ft, kft*lbf).")
@FORCE
def torque_drag(scenario: Path, out: Path | None, units: str, force: bool) -> None:
    """Soft-string torque and drag of the scenario's [well]: torque_drag.csv, summary.json, depth plot."""
    from stickslip.well.command import format_summary, run_torque_drag

    sc = load_scenario_cli(scenario)
    out = out or default_folder(sc.name, "-torque-drag")
    with StagedFolder(out, "torque-drag", force) as tmp:
        summary = run_torque_drag(scenario, tmp, units)
    summary["out"] = str(out)
    _say(format_summary(summary, units))


@app.command(name="inspect")
@click.argument("log", metavar="LOG", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print JSON only.")
def inspect_cmd(log: Path, as_json: bool) -> None:
    """What a rig log holds: format, curves recognised (role, unit), rate, gaps, time span."""
    from stickslip.logs import format_inspection, inspect_log
    from stickslip.report.outputs import jsonable

    info = inspect_log(log)
    _say(json.dumps(jsonable(info)) if as_json else format_inspection(info))


def _log_columns(func):
    """The --time-col/--speed-col/... options (and --sort-time) of a command that reads a rig log."""
    func = SORT_TIME(func)
    for ch, what in (("wob", "WOB"), ("torque", "surface torque"), ("speed", "surface speed"), ("time", "time")):
        func = click.option(f"--{ch}-unit", default=None, help=f"Unit of the {what} curve (wins over the file's).")(func)
        func = click.option(f"--{ch}-col", default=None, help=f"The {what} curve (default: by mnemonic).")(func)
    return func


@app.command(name="severity")
@click.argument("log", metavar="LOG", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--window", default="20 s", show_default=True, help="Window length (a duration: '20 s', '1 min').")
@click.option("--model", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Scenario TOML: also the estimated bit speed's severity.")
@click.option("--method", default=None, help="Estimator for the bit speed (default hybrid).")
@click.option("--out", type=OutFolder(), default=None, help="Output folder (default out/<log name>-severity).")
@FORCE
@UNITS
@_log_columns
def severity_cmd(log: Path, window: str, model: Path | None, method: str | None, out: Path | None,
                 force: bool, units: str | None, **cols) -> None:
    """Rig state and rolling stick-slip severity of a log: severity.csv, severity.png, summary.json."""
    from stickslip.display import check_units
    from stickslip.logs.severity_report import format_severity, run_severity

    seconds = _time_flag(window, "--window")
    out = out or default_folder(f"{log.name.split('.')[0]}-severity")
    with StagedFolder(out, "severity", force) as tmp:
        summary = run_severity(log, tmp, window_s=seconds, model=model, method=method, units=check_units(units),
                               read_options={k: v for k, v in cols.items() if v not in (None, False)})
    for warning in summary.get("warnings") or []:
        print(f"warning: {warning}", file=sys.stderr)
    _say(format_severity(summary, out))


@app.command(name="app")
@click.argument("scenario", required=False, type=click.Path(path_type=Path, dir_okay=False))
@click.option("--port", type=click.IntRange(min=1, max=65535), default=8050, show_default=True, help="Local port.")
@click.option("--no-browser", is_flag=True, help="Do not open a browser window.")
@UNITS
def app_cmd(scenario: Path | None, port: int, no_browser: bool, units: str | None) -> None:
    """Local browser app: explore a scenario, map stick-slip, read a rig log (default: the paper's closed loop)."""
    from stickslip.app import INSTALL_HINT, missing_dependency

    if missing_dependency():
        raise StickslipInputError(f"{INSTALL_HINT} (missing: {missing_dependency()})")
    from stickslip.app.context import AppContext
    from stickslip.app.server import serve

    serve(AppContext.from_path(scenario, units), port=port, open_browser=not no_browser)


def load_scenario_cli(path: Path):
    """Load a scenario (input errors propagate to :func:`main`)."""
    from stickslip.api import load_scenario

    return load_scenario(path)


def main(argv: list[str] | None = None) -> int:
    """Console entry point: run the app, turning input errors into exit code 2.

    Numerical warnings of numpy/scipy are silenced (a failing run ends with its one ``error:`` line);
    other warnings (e.g. a value outside its usual range) print as one ``warning:`` line each.
    """
    import warnings

    import numpy as np

    previous = sys.unraisablehook
    sys.unraisablehook = lambda unraisable: _interrupt_again(unraisable, previous)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            warnings.showwarning = _show_warning
            return _main(argv)
    finally:
        sys.unraisablehook = previous


def _interrupt_again(unraisable, previous) -> None:
    """``sys.unraisablehook`` of a command: a Ctrl-C that lands in a C callback (numba compiling a kernel
    calls back through llvmlite's ctypes) is "ignored" by Python, which prints a traceback and drops the
    interrupt.  Raise it again in the main thread instead, so that the command stops with its one
    ``interrupted`` line; any other unraisable exception goes to the previous hook."""
    if issubclass(unraisable.exc_type, KeyboardInterrupt):
        import _thread
        import threading

        # from another thread, once this hook has returned (raised here, it would be "ignored" again)
        timer = threading.Timer(0.05, _thread.interrupt_main)
        timer.daemon = True
        timer.start()
        return
    previous(unraisable)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"warning: {message}", file=sys.stderr)


def _main(argv: list[str] | None) -> int:
    try:
        app.main(args=argv, prog_name="stickslip", standalone_mode=False)
    except StickslipInputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except SimulationError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except click.exceptions.UsageError as err:
        if type(err).__name__ == "NoArgsIsHelpError" and err.ctx is not None:
            print(err.ctx.get_help())
            return 0
        where = f" ({err.ctx.command_path})" if err.ctx else ""
        print(f"error: {err.format_message()}{where}", file=sys.stderr)
        return 2
    except click.exceptions.Exit as err:
        return err.exit_code
    except click.exceptions.Abort:
        print("aborted", file=sys.stderr)
        return 130
    except (KeyboardInterrupt, Interrupted) as err:
        print(str(err) or "interrupted", file=sys.stderr)
        return 130
    except ArithmeticError as err:
        print(f"error: the computation failed numerically ({err.__class__.__name__}: {err})", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
