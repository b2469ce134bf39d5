"""A progress bar over the scenarios of a study (maps, robustness): one batch per scenario."""

from __future__ import annotations

from collections.abc import Callable, Sequence


def each_scenario(label: str, scenarios: Sequence, runs_each: int, run: Callable, progress: bool = False) -> list:
    """``[run(sc) for sc in scenarios]`` with a bar on stderr advanced by ``runs_each`` per scenario.

    Parameters
    ----------
    label : str
        Bar description (the current scenario's name is appended).
    scenarios : sequence of Scenario
    runs_each : int
        Simulations per scenario (the bar counts simulations).
    run : callable
        ``run(scenario)`` → anything (e.g. a DataFrame of batch rows).
    progress : bool
        Show the bar (it disappears when done).
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   console=Console(stderr=True), disable=not progress, transient=True)
    out = []
    with bar:
        task = bar.add_task(label, total=runs_each * len(scenarios))
        for sc in scenarios:
            bar.update(task, description=f"{label}: {sc.name}")
            out.append(run(sc))
            bar.update(task, advance=runs_each)
    return out
