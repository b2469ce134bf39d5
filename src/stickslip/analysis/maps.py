"""Stick-slip maps: a metric over a two-parameter grid, one panel per controller.

Map file (``stickslip map MAP.toml --out DIR``)::

    scenarios = ["paper-closed-loop.toml", "pi-stiff.toml"]   # relative to the map file
    metric = "ssi"                   # any batch metric, e.g. stick_fraction
    engine = "fast"                  # optional: default "contact" for a scenario with a [well], else "fast"
    duration = "100 s"               # optional override
    [x]
    name = "wob_N"
    range = { start = "60 kN", stop = "160 kN", num = 11 }
    [y]
    name = "omega_ref_rad_s"
    range = { start = 2, stop = 14, num = 7 }
"""

from __future__ import annotations

from pathlib import Path
import numpy as np

from stickslip.errors import StickslipInputError
from stickslip.runs.chunks import CONTACT_METRICS
from stickslip.sim.batch import METRICS, simulate_batch
from stickslip.tomlfile import check_keys, read_toml
from stickslip.units import to_si


class MapStudy:
    """A validated map file."""

    def __init__(self, path: Path) -> None:
        from stickslip.api import load_scenario
        from stickslip.study import _axis, engine_key

        path = Path(path)
        data, src = read_toml(path, "map")
        check_keys(data, {"name", "description", "scenarios", "metric", "engine", "duration", "x", "y"}, src)
        names = data.get("scenarios")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise StickslipInputError(f"{src}: scenarios: needs a list of scenario files, got {names!r}")
        self.scenarios = [load_scenario((path.parent / n).resolve()) for n in names]
        self.metric = data.get("metric", "ssi")
        #: engine of each scenario (the ``engine`` key, else "contact" for a [well] and "fast" otherwise)
        self.engines = [engine_key(data, sc, src) for sc in self.scenarios]
        self.engine = data.get("engine", self.engines[0])
        known = METRICS + (CONTACT_METRICS if all(e == "contact" for e in self.engines) else ())
        if self.metric not in known:
            raise StickslipInputError(f"{src}: metric: must be one of {', '.join(known)}, got {self.metric!r}")
        if "duration" in data:
            d = to_si(data["duration"], "time", f"{src}: duration")
            self.scenarios = [sc.with_overrides(duration=d) for sc in self.scenarios]
        self.axes: dict[str, tuple[str, np.ndarray]] = {}
        for ax in ("x", "y"):
            spec = data.get(ax)
            if not isinstance(spec, dict) or "name" not in spec or "range" not in spec:
                raise StickslipInputError(f"{src}: {ax}: needs a table with 'name' and 'range', got {spec!r}")
            try:
                self.axes[ax] = (spec["name"], _axis(spec["name"], spec["range"], f"{ax}.range"))
            except StickslipInputError as err:
                raise StickslipInputError(f"{src}: {err}") from None
        self.name = data.get("name", path.stem)
        self.description = str(data.get("description", "") or "")


def run_map(study: MapStudy, executor: str = "local", scheduler: str | None = None, workers: int | None = None,
            progress: bool = False):
    """Simulate every grid point for every scenario (``progress``: a bar on stderr per scenario).

    Returns
    -------
    pandas.DataFrame
        Columns ``scenario``, ``engine``, the two parameters, the metrics and ``status``.
    """
    import pandas as pd

    (xn, xv), (yn, yv) = study.axes["x"], study.axes["y"]
    X, Y = np.meshgrid(xv, yv, indexing="ij")
    from stickslip.analysis.progress import each_scenario

    per_scenario = getattr(study, "engines", None) or [study.engine] * len(study.scenarios)
    engines = {id(sc): engine for sc, engine in zip(study.scenarios, per_scenario)}

    def one(sc):
        engine = engines[id(sc)]
        df = simulate_batch(sc, {xn: X.ravel(), yn: Y.ravel()}, engine=engine, executor=executor,
                            scheduler=scheduler, workers=workers)
        df.insert(0, "engine", engine)
        df.insert(0, "scenario", sc.name)
        return df

    frames = each_scenario(f"map {study.name}", study.scenarios, X.size, one, progress)
    return pd.concat(frames, ignore_index=True)


#: Batch parameter -> (axis label, quantity kind for its unit; None = a ratio).
PARAMETER_LABELS = {
    "wob_N": ("WOB", "force"),
    "wob_scale": ("WOB scale", None),
    "omega_ref_rad_s": ("reference speed", "speed"),
    "torque_top_Nm": ("top torque", "torque"),
    "mu_static": ("static friction coefficient μ_s", None),
    "mu_coulomb": ("Coulomb friction coefficient μ_c", None),
    "gamma_b": ("friction decay γ_b", None),
    "inertia_scale": ("inertia scale", None),
    "stiffness_scale": ("stiffness scale", None),
    "damping_scale": ("damping scale", None),
    "delay_s": ("measurement delay", "time"),
    "noise_rad_s": ("speed-sensor noise", "speed"),
    "well_friction_scale": ("wellbore friction factor scale", None),
}
#: Batch metric -> (colour-bar label, quantity kind).
METRIC_LABELS = {
    "ssi": ("stick-slip severity (max−min)/(2·mean)", None),
    "stick_fraction": ("stick fraction", None),
    "peak_bit_rad_s": ("peak bit speed", "speed"),
    "n_stick_events": ("stick events", None),
    "settling_time_s": ("settling time", "time"),
    "peak_torque_top_Nm": ("peak top torque", "torque"),
    "torque_top_swing_Nm": ("top-torque swing, second half", "torque"),
}


def _label(table: dict, name: str, units: str) -> tuple[str, float]:
    from stickslip.display import axis_factor, axis_label, kind_of_key

    text, kind = table.get(name, (name.replace("_", " "), kind_of_key(name)))
    if kind is None:
        return f"{text} [-]", 1.0
    return axis_label(text, kind, units), axis_factor(kind, units)


def map_figure(df, x: str, y: str, metric: str, title: str = "", units: str = "si",
               panel_titles: dict[str, str] | None = None):
    """One colour panel per scenario (shared colour scale), axes and colour bar labelled with units.

    Parameters
    ----------
    df : pandas.DataFrame
        :func:`run_map` table (SI).
    x, y, metric : str
        Column names.
    title : str
    units : {"si", "field"}
        Axis units: kN / rad/s / kN·m, or klbf / rpm / kft·lbf.
    panel_titles : dict, optional
        Scenario name -> panel title (e.g. its description).
    """
    import textwrap

    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(df["scenario"]))
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names) + 1, 4.2), squeeze=False, sharey=True,
                             layout="constrained")
    (xl, fx), (yl, fy), (ml, fm) = _label(PARAMETER_LABELS, x, units), _label(PARAMETER_LABELS, y, units), \
        _label(METRIC_LABELS, metric, units)
    vals = df[metric].to_numpy(dtype=float) * fm
    finite = vals[np.isfinite(vals)]
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    mesh = None
    for ax, name in zip(axes[0], names):
        sub = df[df["scenario"] == name]
        xs, ys = np.unique(sub[x]), np.unique(sub[y])
        grid = sub.pivot_table(index=y, columns=x, values=metric, aggfunc="first").reindex(index=ys, columns=xs)
        mesh = ax.pcolormesh(xs * fx, ys * fy, grid.to_numpy() * fm, shading="nearest", vmin=vmin, vmax=vmax,
                             cmap="magma_r")
        ax.set_title(textwrap.fill((panel_titles or {}).get(name, name), 44), fontsize=9)
        ax.set_xlabel(xl)
        ax.xaxis.set_major_locator(plt.MaxNLocator(5))
        ax.tick_params(axis="x", labelrotation=30)
    axes[0][0].set_ylabel(yl)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[0].tolist(), label=ml)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


__all__ = ["MapStudy", "map_figure", "run_map"]
