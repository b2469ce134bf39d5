"""Robustness studies: every controller against the same Monte-Carlo of uncertain conditions.

Study file (``stickslip robustness STUDY.toml --out DIR``)::

    name = "robustness-paper"
    controllers = ["paper-closed-loop.toml", "paper-smc.toml", "pi-stiff.toml", "soft-pi.toml",
                   "ztorque.toml", "softspeed.toml"]
    n = 1000                     # cases (the same cases for every controller)
    seed = 1
    engine = "fast"              # top drives no compiled kernel takes run on the reference engine;
                                 # default "contact" for a scenario with a [well] table
    duration = "100 s"
    ssi_threshold = 0.1          # suppressed = no stick in the second half and SSI below this
    [uncertain]                  # any batch parameter, as in a sweep's [monte_carlo]
    wob_N = { dist = "uniform", low = "80 kN", high = "140 kN" }
    mu_static = { dist = "normal", mean = 0.8, std = 0.04 }
    inertia_scale = { dist = "normal", mean = 1.0, std = 0.05 }

A case counts as *suppressed* when the run finished, the bit never sticks in
the second half of the run, and the SSI there is below ``ssi_threshold``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from stickslip.errors import StickslipInputError
from stickslip.tomlfile import check_keys, read_toml
from stickslip.units import to_si


class RobustnessStudy:
    """A validated robustness study file."""

    def __init__(self, path: Path) -> None:
        from stickslip.api import load_scenario
        from stickslip.sim.batch import check_overrides
        from stickslip.study import engine_key, parameter_table

        path = Path(path)
        data, src = read_toml(path, "study")
        check_keys(data, {"name", "description", "controllers", "n", "seed", "engine", "duration", "ssi_threshold",
                          "uncertain"}, src)
        names = data.get("controllers")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise StickslipInputError(f"{src}: controllers: needs a list of scenario files, got {names!r}")
        self.scenarios = [load_scenario((path.parent / n).resolve()) for n in names]
        self.name = data.get("name", path.stem)
        #: engine of each controller's scenario (the ``engine`` key, else "contact" for a [well], else "fast")
        self.engines = [engine_key(data, sc, src) for sc in self.scenarios]
        self.engine = data.get("engine", self.engines[0])
        self.threshold = data.get("ssi_threshold", 0.1)
        if not isinstance(self.threshold, (int, float)) or isinstance(self.threshold, bool) or not self.threshold > 0:
            raise StickslipInputError(f"{src}: ssi_threshold: must be a number > 0, got {self.threshold!r}")
        if "duration" in data:
            d = to_si(data["duration"], "time", f"{src}: duration")
            self.scenarios = [sc.with_overrides(duration=d) for sc in self.scenarios]
        mc = {"n": data.get("n"), "seed": data.get("seed"), **(data.get("uncertain") or {})}
        try:
            self.names, self.table, _ = parameter_table({"monte_carlo": mc}, src)
            check_overrides({k: self.table[:, i] for i, k in enumerate(self.names)})
        except StickslipInputError as err:
            msg = str(err).replace("monte_carlo.", "uncertain.").replace("uncertain.n:", "n:").replace(
                "uncertain.seed:", "seed:")
            raise StickslipInputError(msg if msg.startswith(src) else f"{src}: {msg}") from None


def run_study(study: RobustnessStudy, executor: str = "local", scheduler: str | None = None,
              workers: int | None = None, progress: bool = False):
    """All controllers × all cases (``progress``: a bar on stderr, advanced per controller).

    Returns
    -------
    pandas.DataFrame
        ``controller`` (scenario name), ``case``, the uncertain inputs, the
        batch metrics, ``status`` and ``suppressed``.
    """
    import pandas as pd

    from stickslip.analysis.progress import each_scenario

    overrides = {k: study.table[:, i] for i, k in enumerate(study.names)}
    engines = {id(sc): engine for sc, engine in zip(study.scenarios, study.engines)}
    frames = each_scenario(f"robustness {study.name}", study.scenarios, study.table.shape[0],
                           lambda sc: _controller_rows(study, sc, overrides, executor, scheduler, workers,
                                                       engines[id(sc)]), progress)
    return pd.concat(frames, ignore_index=True)


def _controller_rows(study: RobustnessStudy, sc, overrides, executor, scheduler, workers, engine: str):
    """One controller's batch, with the ``engine``, ``case``, ``controller`` and ``suppressed`` columns."""
    from stickslip.sim.batch import simulate_batch
    try:
        df = simulate_batch(sc, overrides, engine=engine, executor=executor, scheduler=scheduler, workers=workers)
    except StickslipInputError as err:
        if engine != "fast" or "engine='reference'" not in str(err):
            raise
        engine = "reference"  # a top drive neither compiled kernel takes
        df = simulate_batch(sc, overrides, engine=engine, executor=executor, scheduler=scheduler, workers=workers)
    df.insert(0, "engine", engine)
    df.insert(0, "case", np.arange(len(df)))
    df.insert(0, "controller", sc.name)
    ok = df["status"] == "ok"
    df["suppressed"] = ok & (df["stick_fraction"] == 0) & (df["ssi"] < study.threshold)
    return df


def summarise(df, threshold: float) -> list[dict[str, object]]:
    """Per controller: fraction suppressed, failed runs, metric quantiles (5/50/95 %)."""
    out = []
    for name, sub in df.groupby("controller", sort=False):
        ok = sub[sub["status"] == "ok"]
        row: dict[str, object] = {
            "controller": name,
            "cases": int(len(sub)),
            "suppressed_fraction": float(sub["suppressed"].mean()),
            "diverged_or_failed": int((sub["status"] != "ok").sum()),
            "ssi_threshold": threshold,
        }
        for key in ("ssi", "settling_time_s", "peak_torque_top_Nm", "peak_bit_rad_s"):
            vals = ok[key].to_numpy(dtype=float)
            vals = vals[np.isfinite(vals)]
            row[key] = {q: float(np.quantile(vals, p)) if vals.size else math.nan
                        for q, p in (("p05", 0.05), ("p50", 0.5), ("p95", 0.95))}
        row["settled_fraction"] = float(np.isfinite(sub["settling_time_s"].to_numpy(dtype=float)).mean())
        out.append(row)
    return sorted(out, key=lambda r: -r["suppressed_fraction"])


def robustness_figure(df, threshold: float, title: str = ""):
    """Suppression fraction per controller and the SSI distribution (ECDF)."""
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    names = list(dict.fromkeys(df["controller"]))
    names.sort(key=lambda n: df[df["controller"] == n]["suppressed"].mean())  # best suppression on top
    frac = [df[df["controller"] == n]["suppressed"].mean() for n in names]
    failed = [int((df[df["controller"] == n]["status"] != "ok").sum()) for n in names]
    ax1.barh(names, frac, color="C0")
    ax1.set_xlim(0, 1)
    ax1.set_xlabel("cases with stick-slip suppressed [fraction]")
    for y, (f, nf) in enumerate(zip(frac, failed)):
        label = f"{100 * f:.0f} %" + (f"  ({nf} diverged/failed)" if nf else "")
        inside = f > 0.6
        ax1.text(f - 0.02 if inside else f + 0.02, y, label, va="center", ha="right" if inside else "left",
                 fontsize=8, color="white" if inside else "black")
    for n in reversed(names):
        vals = np.sort(df[(df["controller"] == n) & (df["status"] == "ok")]["ssi"].to_numpy(dtype=float))
        if vals.size:
            ax2.step(vals, np.arange(1, vals.size + 1) / len(df[df["controller"] == n]), where="post", label=n)
    ax2.axvline(threshold, color="k", ls=":", lw=0.8)
    ax2.set_xscale("symlog", linthresh=1e-3)
    ax2.set_xlim(left=0.0)
    ax2.set_xlabel("SSI over the second half [-]")
    ax2.set_ylabel("cases with SSI ≤ x [fraction]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def markdown_table(summary: list[dict[str, object]]) -> str:
    """The summary as a Markdown table."""
    lines = [
        "| controller | suppressed | failed/diverged | SSI p50 (p95) | settling p50 [s] | peak torque p95 [kN·m] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in summary:
        ssi, st, tq = r["ssi"], r["settling_time_s"], r["peak_torque_top_Nm"]
        lines.append(
            f"| {r['controller']} | {100 * r['suppressed_fraction']:.1f} % | {r['diverged_or_failed']} | "
            f"{ssi['p50']:.3g} ({ssi['p95']:.3g}) | {st['p50']:.1f} | {tq['p95'] / 1e3:.1f} |"
        )
    return "\n".join(lines)
