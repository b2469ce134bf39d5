"""Sweeps and stability maps: TOML study files → batches → partitioned Parquet.

Sweep file (``stickslip sweep SWEEP.toml --out DIR``)::

    scenario = "paper-closed-loop.toml"   # relative to the sweep file
    engine = "fast"                       # or "reference", "contact" (default "contact" for a [well])
    chunk_size = 250                      # rows per Parquet part (and per task)

    [grid]                                # full factorial ...
    wob_N = { start = "80 kN", stop = "130 kN", num = 11 }
    omega_ref_rad_s = [4, 8, 12]

    # ... or seeded Monte-Carlo:
    # [monte_carlo]
    # n = 1000
    # seed = 1
    # wob_N = { dist = "uniform", low = "80 kN", high = "130 kN" }
    # mu_static = { dist = "normal", mean = 0.8, std = 0.04 }

Output: ``DIR/manifest.json`` (what was asked, how many chunks, which are
done), ``DIR/inputs.parquet`` (the full parameter table) and
``DIR/results/part-NNNNN.parquet`` (inputs + metrics per row, one file per
chunk, each written atomically under a unique temporary name).  Running the
same sweep into the same folder again resumes: finished chunks are kept, the
rest is run.

Resuming trusts nothing it cannot prove.  Each part carries, in its Parquet
metadata, the sweep's digest (content hash of the parameter table, the
scenario file, the engine, the settings and the package version), its chunk
index, its row range and the hash of its own input rows; a part whose proof
does not match this sweep is refused, manifest or not.  The folder is locked
(``fcntl.flock`` on ``DIR/.lock``) by the process writing it, so a second
sweep into the same folder is refused at once.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from stickslip.errors import StickslipInputError, fail
from stickslip.tomlfile import check_keys, read_toml
from stickslip.runs.chunks import METRICS, metric_columns
from stickslip.runs.executors import chunks_of, execute
from stickslip.runs.engines import batch_engine, check_supported, setup_for
from stickslip.runs.overrides import PARAMETERS, check_overrides
from stickslip.units import to_si
from stickslip.well.spec import contact_needs_well

#: Unit kind of each batch parameter (for quantity strings in study files).
PARAMETER_KINDS = {
    "wob_N": "force",
    "omega_ref_rad_s": "speed",
    "torque_top_Nm": "torque",
}
MANIFEST_VERSION = 2
#: Parquet metadata key holding a part's proof of origin.
PART_KEY = b"stickslip.part"
#: Lock file of a sweep folder (held with ``fcntl.flock`` while writing).
LOCK_NAME = ".lock"
#: Entries a sweep folder may hold.
SWEEP_ENTRIES = {"manifest.json", "inputs.parquet", "results", LOCK_NAME}


#: Values of the ``engine`` key of a sweep, map or robustness file.
STUDY_ENGINES = ("fast", "reference", "contact")


def engine_key(data: dict[str, Any], scenario, src: str) -> str:
    """The engine a study file runs ``scenario`` on: its ``engine`` key, else
    :func:`~stickslip.runs.engines.batch_engine` (``"contact"`` for a scenario with a ``[well]`` table).

    Raises
    ------
    StickslipInputError
        An unknown engine, or ``"contact"`` for a scenario without ``[well]`` (one line naming the key).
    """
    engine = data.get("engine")
    if engine is None:
        return batch_engine(scenario)
    if engine not in STUDY_ENGINES:
        raise StickslipInputError(f"{src}: engine: must be one of {', '.join(STUDY_ENGINES)}, got {engine!r}")
    contact_needs_well(f"{src}: engine", engine, scenario.spec.well, scenario.name)
    return engine


def package_version() -> str:
    """The installed stickslip version (part of every sweep digest)."""
    from importlib import metadata

    try:
        return metadata.version("stickslip")
    except metadata.PackageNotFoundError:  # pragma: no cover - source tree without install
        from stickslip import __version__

        return __version__


def _value(name: str, value: Any, field: str) -> float:
    return to_si(value, PARAMETER_KINDS.get(name, "dimensionless"), field)


def _axis(name: str, spec: Any, field: str) -> np.ndarray:
    """Values of one grid axis: a list, or ``{start, stop, num}`` (linear)."""
    if name not in PARAMETERS:
        raise fail(field, f"unknown parameter (known: {', '.join(PARAMETERS)})", name)
    if isinstance(spec, list):
        if not spec:
            raise fail(field, "needs at least one value", spec)
        return np.array([_value(name, v, f"{field}[{i}]") for i, v in enumerate(spec)])
    if isinstance(spec, dict):
        unknown = set(spec) - {"start", "stop", "num"}
        if unknown or not {"start", "stop", "num"} <= set(spec):
            raise fail(field, "a range is a table with start, stop and num", spec)
        num = spec["num"]
        if not isinstance(num, int) or isinstance(num, bool) or num < 1 or num > 1_000_000:
            raise fail(f"{field}.num", "must be an integer from 1 to 1000000", num)
        return np.linspace(_value(name, spec["start"], f"{field}.start"), _value(name, spec["stop"], f"{field}.stop"), num)
    raise fail(field, "must be a list of values or a {start, stop, num} table", spec)


def _sample(name: str, spec: Any, n: int, rng: np.random.Generator, field: str) -> np.ndarray:
    if name not in PARAMETERS:
        raise fail(field, f"unknown parameter (known: {', '.join(PARAMETERS)})", name)
    if not isinstance(spec, dict) or "dist" not in spec:
        raise fail(field, "needs a table with 'dist' = uniform | normal | lognormal", spec)
    dist = spec["dist"]
    keys = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "sigma")}
    if dist not in keys:
        raise fail(f"{field}.dist", "must be uniform, normal or lognormal", dist)
    extra = set(spec) - {"dist", *keys[dist]}
    if extra:
        raise fail(f"{field}.{sorted(extra)[0]}", f"unknown key for dist '{dist}'", spec[sorted(extra)[0]])
    for key in keys[dist]:
        if key not in spec:
            raise fail(f"{field}.{key}", "missing value", None)
    if dist == "uniform":
        low, high = (_value(name, spec[k], f"{field}.{k}") for k in ("low", "high"))
        if not high > low:
            raise fail(f"{field}.high", f"must exceed low = {low}", high)
        return rng.uniform(low, high, n)
    if dist == "normal":
        mean = _value(name, spec["mean"], f"{field}.mean")
        std = _value(name, spec["std"], f"{field}.std")
        if std < 0:
            raise fail(f"{field}.std", "must be >= 0", std)
        return rng.normal(mean, std, n)
    median = _value(name, spec["median"], f"{field}.median")
    sigma = float(spec["sigma"])
    return median * np.exp(rng.normal(0.0, sigma, n))


def parameter_table(data: dict[str, Any], source: str) -> tuple[list[str], np.ndarray, str]:
    """The (names, table, kind) of a sweep file's ``[grid]`` or ``[monte_carlo]``."""
    has_grid, has_mc = "grid" in data, "monte_carlo" in data
    if has_grid == has_mc:
        raise StickslipInputError(f"{source}: give exactly one of [grid] or [monte_carlo], got {'both' if has_grid else 'neither'}")
    if has_grid:
        grid = data["grid"]
        if not isinstance(grid, dict) or not grid:
            raise StickslipInputError(f"{source}: grid: needs at least one parameter")
        axes = {name: _axis(name, spec, f"grid.{name}") for name, spec in grid.items()}
        mesh = np.meshgrid(*axes.values(), indexing="ij")
        return list(axes), np.column_stack([m.ravel() for m in mesh]), "grid"
    mc = dict(data["monte_carlo"])
    n = mc.pop("n", None)
    seed = mc.pop("seed", None)
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 10_000_000:
        raise StickslipInputError(f"{source}: monte_carlo.n: must be an integer from 1 to 10000000, got {n!r}")
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise StickslipInputError(f"{source}: monte_carlo.seed: must be an integer (results are reproducible), got {seed!r}")
    if not mc:
        raise StickslipInputError(f"{source}: monte_carlo: needs at least one parameter distribution")
    rng = np.random.default_rng(seed)
    cols = {name: _sample(name, spec, n, rng, f"monte_carlo.{name}") for name, spec in mc.items()}
    return list(cols), np.column_stack(list(cols.values())), "monte_carlo"


class Sweep:
    """A validated sweep file.

    Attributes
    ----------
    scenario : Scenario
    names : list of str
        Parameter names.
    table : ndarray, shape (N, len(names))
    engine : str
    chunk_size : int
    digest : str
        Hash of the parameter table, scenario file and settings (resume check).
    """

    def __init__(self, path: Path) -> None:
        from stickslip.api import load_scenario

        path = Path(path)
        data, src = read_toml(path, "sweep")
        check_keys(data, {"scenario", "engine", "chunk_size", "duration", "grid", "monte_carlo", "name", "description"}, src)
        if not isinstance(data.get("scenario"), str):
            raise StickslipInputError(f"{src}: scenario: missing value (path of the base scenario file)")
        scen_path = (path.parent / data["scenario"]).resolve()
        self.scenario = load_scenario(scen_path)
        if "duration" in data:
            from stickslip.ranges import check

            seconds = to_si(data["duration"], "time", f"{src}: duration")
            seconds = check("simulation.duration", seconds, f"{src}: duration")
            self.scenario = self.scenario.with_overrides(duration=seconds)
        self.engine = engine_key(data, self.scenario, src)
        self.chunk_size = data.get("chunk_size", 250)
        if not isinstance(self.chunk_size, int) or isinstance(self.chunk_size, bool) or self.chunk_size < 1:
            raise StickslipInputError(f"{src}: chunk_size: must be an integer >= 1, got {self.chunk_size!r}")
        try:
            self.names, self.table, self.kind = parameter_table(data, src)
            check_overrides({k: self.table[:, i] for i, k in enumerate(self.names)})
        except StickslipInputError as err:
            msg = str(err)
            raise StickslipInputError(msg if msg.startswith(src) else f"{src}: {msg}") from None
        try:
            check_supported(setup_for(self.scenario, dict(zip(self.names, self.table[0])), 0, self.engine), self.engine)
        except StickslipInputError as err:
            raise StickslipInputError(f"{src}: {err}") from None
        h = hashlib.sha256()
        h.update(scen_path.read_bytes())
        h.update(json.dumps([self.names, self.engine, self.chunk_size, dict(self.scenario.overrides),
                             package_version()]).encode())
        h.update(np.ascontiguousarray(self.table).tobytes())
        self.digest = h.hexdigest()
        self.path = path

    @property
    def n_rows(self) -> int:
        """Number of runs."""
        return int(self.table.shape[0])

    @property
    def n_chunks(self) -> int:
        """Number of Parquet parts."""
        return len(chunks_of(self.n_rows, self.chunk_size))


def part_path(out: Path, index: int) -> Path:
    """``DIR/results/part-NNNNN.parquet``."""
    return Path(out) / "results" / f"part-{index:05d}.parquet"


def _atomic(path: Path, write) -> None:
    """``write(tmp)`` into a uniquely named temporary file beside ``path``, then rename it over ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _write_parquet_atomic(path: Path, table, proof: dict | None = None) -> None:
    import pyarrow.parquet as pq

    if proof is not None:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), PART_KEY: json.dumps(proof).encode()})
    _atomic(Path(path), lambda tmp: pq.write_table(table, tmp))


def _write_text_atomic(path: Path, text: str) -> None:
    _atomic(Path(path), lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def part_proof(sweep: "Sweep", index: int) -> dict[str, Any]:
    """What a part must carry to be resumed: sweep digest, chunk, rows, hash of its input rows, version."""
    a, b = chunks_of(sweep.n_rows, sweep.chunk_size)[index]
    rows = hashlib.sha256(json.dumps(sweep.names).encode())
    rows.update(np.ascontiguousarray(sweep.table[a:b]).tobytes())
    return {"sweep": sweep.digest, "chunk": index, "rows": [a, b], "inputs": rows.hexdigest(),
            "version": package_version()}


def part_problem(path: Path, sweep: "Sweep", index: int) -> str | None:
    """Why the part at ``path`` cannot be resumed as chunk ``index`` of ``sweep`` (None: it belongs)."""
    import pyarrow.parquet as pq

    try:
        meta = pq.read_metadata(path)
    except Exception:  # noqa: BLE001 - any unreadable file is refused alike
        return "it is not a readable Parquet file"
    raw = (meta.schema.to_arrow_schema().metadata or {}).get(PART_KEY)
    if raw is None:
        return "it carries no proof of which sweep wrote it"
    try:
        proof = json.loads(raw)
    except ValueError:
        return "its proof of origin is unreadable"
    expected = part_proof(sweep, index)
    for key, what in (("version", "another stickslip version"), ("sweep", "a different sweep"),
                      ("chunk", "another chunk"), ("rows", "other rows"), ("inputs", "other inputs")):
        if proof.get(key) != expected[key]:
            return f"it was written by {what}" if key in ("version", "sweep") else f"it holds {what}"
    a, b = expected["rows"]
    if meta.num_rows != b - a:
        return f"it holds {meta.num_rows} rows instead of {b - a}"
    return None


@contextlib.contextmanager
def locked(out: Path):
    """Hold an exclusive ``flock`` on ``out/.lock`` (refuse at once if another process holds it)."""
    import fcntl

    fh = open(Path(out) / LOCK_NAME, "a+")  # noqa: SIM115 - closed in finally
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StickslipInputError(f"--out: another sweep is writing '{out}'") from None
        yield
    finally:
        fh.close()


def check_scheduler(executor: str, scheduler: str | None) -> None:
    """Refuse a malformed dask scheduler address before any work (``--scheduler``)."""
    if scheduler is None:
        return
    if executor != "dask":
        raise fail("--scheduler", "needs --executor dask", scheduler)
    try:
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError:  # pragma: no cover - the dask extra is missing; execute() says so
        return
    try:
        scheme, loc = parse_address(scheduler)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(loc)
    except (ValueError, TypeError) as err:
        raise fail("--scheduler", f"not a dask scheduler address like tcp://host:8786 ({err})", scheduler) from None
    if " " in scheduler:
        raise fail("--scheduler", "not a dask scheduler address like tcp://host:8786", scheduler)


def rows_table(rows: list[dict], names: list[str], start: int, metrics: tuple[str, ...] = METRICS):
    """A pyarrow Table of batch rows with a leading ``run`` index column (and the ``metrics`` columns)."""
    import pyarrow as pa

    cols: dict[str, Any] = {"run": pa.array(np.arange(start, start + len(rows)), pa.int64())}
    for k in names:
        cols[k] = pa.array([r[k] for r in rows], pa.float64())
    for k in metrics:
        typ = pa.int64() if k == "n_stick_events" else pa.float64()
        vals = [r[k] for r in rows]
        if typ == pa.int64():
            vals = [None if (isinstance(v, float) and np.isnan(v)) else int(v) for v in vals]
        cols[k] = pa.array(vals, typ)
    cols["status"] = pa.array([r["status"] for r in rows], pa.string())
    cols["status_code"] = pa.array([int(r.get("status_code", 0 if r["status"] == "ok" else -1)) for r in rows],
                                   pa.int64())
    return pa.table(cols)


def _new_manifest(sweep: "Sweep") -> dict[str, Any]:
    return {
        "version": MANIFEST_VERSION,
        "package_version": package_version(),
        "sweep": str(sweep.path),
        "scenario": sweep.scenario.name,
        "kind": sweep.kind,
        "engine": sweep.engine,
        "parameters": sweep.names,
        "metrics": list(metric_columns(sweep.engine)),
        "n_rows": sweep.n_rows,
        "chunk_size": sweep.chunk_size,
        "n_chunks": sweep.n_chunks,
        "digest": sweep.digest,
    }


def _clear(out: Path) -> None:
    import shutil

    for entry in out.iterdir():
        if entry.name == LOCK_NAME:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _proven_parts(sweep: "Sweep", out: Path) -> set[int]:
    """Chunk indices of the parts in ``out/results`` — each proven to belong to ``sweep``, or refused."""
    results = out / "results"
    for stale in results.glob(".*.tmp"):  # unfinished writes of a killed run (we hold the lock)
        stale.unlink(missing_ok=True)
    done = set()
    for path in sorted(results.iterdir()) if results.is_dir() else []:
        name = path.name
        index = int(name[5:10]) if len(name) == 18 and name.startswith("part-") and name.endswith(".parquet") \
            and name[5:10].isdigit() else None
        if index is None or index >= sweep.n_chunks:
            problem = "it is not a part of this sweep"
        else:
            problem = part_problem(path, sweep, index)
        if problem:
            raise StickslipInputError(
                f"--out: '{path}' does not belong to this sweep ({problem}); choose another folder, "
                "delete it or pass --force to replace it"
            )
        done.add(index)
    return done


def open_folder(sweep: "Sweep", out: Path, force: bool = False) -> tuple[dict[str, Any], set[int]]:
    """Check (or prepare) a sweep folder the caller holds locked; the manifest and the chunks done."""
    from stickslip.report.outdir import claim, write_marker
    import pyarrow as pa

    claim(out, "sweep", force, keep=[LOCK_NAME])
    manifest_path = out / "manifest.json"
    manifest = None
    if manifest_path.exists():
        try:
            manifest = json.loads(manifest_path.read_text())
        except (OSError, ValueError):
            manifest = {}
        if manifest.get("digest") != sweep.digest:
            if not force:
                raise StickslipInputError(
                    f"--out: '{out}' holds the results of a different sweep (manifest digest differs); "
                    "choose another folder, delete it or pass --force to replace it"
                )
            _clear(out)
            manifest = None
    if force:
        try:
            done = _proven_parts(sweep, out)
        except StickslipInputError:
            _clear(out)
            manifest, done = None, set()
    else:
        done = _proven_parts(sweep, out)
    write_marker(out, "sweep")
    (out / "results").mkdir(exist_ok=True)
    if manifest is None or not (out / "inputs.parquet").exists():
        manifest = _new_manifest(sweep)
        inputs = pa.table({"run": np.arange(sweep.n_rows), **{k: sweep.table[:, i] for i, k in enumerate(sweep.names)}})
        _write_parquet_atomic(out / "inputs.parquet", inputs)
    return manifest, done


def run_sweep(sweep: Sweep, out: Path, executor: str = "local", scheduler: str | None = None,
              progress: bool = True, workers: int | None = None, force: bool = False) -> dict[str, Any]:
    """Run (or resume) a sweep into ``out``.

    The folder is locked for the whole run; every part already there must
    prove it belongs to this sweep (:func:`part_problem`), else the run is
    refused (``force`` clears the folder instead).  A run that fails before
    writing any part removes the folder it created.

    Returns
    -------
    dict
        The manifest (``n_rows``, ``n_chunks``, ``done`` chunk indices, …).
    """
    import shutil

    from stickslip.report.outdir import probe_writable

    out = Path(out)
    check_scheduler(executor, scheduler)
    made = probe_writable(out)
    wrote = [False]
    try:
        with locked(out):
            try:
                manifest, done = open_folder(sweep, out, force)
                return _run_parts(sweep, out, manifest, done, executor, scheduler, progress, workers, wrote)
            except BaseException:
                if made and made[-1] == out.absolute() and not wrote[0]:
                    shutil.rmtree(out, ignore_errors=True)  # ours, locked, nothing finished in it
                raise
    except BaseException:
        for folder in reversed(made):
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def _run_parts(sweep, out, manifest, done, executor, scheduler, progress, workers, wrote) -> dict[str, Any]:
    import time

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    manifest_path = out / "manifest.json"
    bounds = chunks_of(sweep.n_rows, sweep.chunk_size)

    def write_manifest() -> None:
        manifest["done"] = sorted(done)
        manifest["complete"] = len(done) == sweep.n_chunks
        _write_text_atomic(manifest_path, json.dumps(manifest, indent=2) + "\n")

    write_manifest()
    remaining = sum(b - a for i, (a, b) in enumerate(bounds) if i not in done)
    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[rate]:.0f} runs/s"), TimeRemainingColumn()]
    tic = time.perf_counter()
    with Progress(*columns, disable=not progress, transient=False) as bar:
        task = bar.add_task(f"sweep {sweep.scenario.name}", total=remaining, rate=0.0)
        count = [0]

        def on_chunk(index: int, rows: list[dict]) -> None:
            _write_parquet_atomic(part_path(out, index), rows_table(rows, sweep.names, bounds[index][0],
                                                                        metric_columns(sweep.engine)),
                                  proof=part_proof(sweep, index))
            wrote[0] = True
            done.add(index)
            write_manifest()
            count[0] += len(rows)
            bar.update(task, advance=len(rows), rate=count[0] / max(time.perf_counter() - tic, 1e-9))

        execute(sweep.scenario, sweep.names, sweep.table, sweep.engine, executor, scheduler,
                sweep.chunk_size, workers, on_chunk=on_chunk, skip=set(done))
    manifest["elapsed_s"] = time.perf_counter() - tic
    write_manifest()
    return manifest


def read_results(out: Path):
    """All finished rows of a sweep folder as one pyarrow Table, ordered by ``run``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted((Path(out) / "results").glob("part-*.parquet"))
    if not parts:
        raise StickslipInputError(f"{out}: no finished sweep chunks")
    table = pa.concat_tables([pq.read_table(p) for p in parts])
    return table.sort_by("run")
