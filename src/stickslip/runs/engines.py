"""The engine registry: one name → one function that simulates a :class:`~stickslip.runs.overrides.RunSetup`.

Like :data:`scipy.integrate._ivp.ivp.METHODS`, :data:`ENGINES` maps the names
users type (``engine="reference"``, ``engine="fast"``) to the code that runs
them; the front door (:func:`stickslip.simulate`) and the batch code both go
through :func:`run`, so the choice of engine is made in one place.

``"reference"``
    :func:`stickslip.sim.hybrid.simulate_hybrid`: scipy's ``solve_ivp`` with
    events located by root finding — the accurate check of everything else.
``"fast"``
    The compiled engines.  :func:`fast_method` decides between them from the
    top drive's closed-loop contract (:func:`stickslip.sim.rk.loop_form`): the
    exact modal engine (:func:`stickslip.sim.fast.simulate_fast`) takes a
    linear closed loop — no ``sat`` element (``sat_gain == 0``) and no
    realistic actuator around the law (not ``wrapped``); the compiled
    Runge–Kutta engine (:func:`stickslip.sim.rk.simulate_rk`) takes the rest.
``"contact"``
    Friction against the wellbore at every node (:func:`stickslip.well.engine.simulate_setup`); the setup
    must carry the wellbore (:func:`stickslip.well.engine.contact_setup`, done by :func:`stickslip.simulate`
    and, per run of a batch, by :func:`setup_for`).  :func:`batch_engine` makes it the default of batches,
    sweeps, maps and robustness studies on a scenario with a ``[well]`` table.

To add an engine, write ``def simulate_mine(setup: RunSetup) -> Result`` and
add it to :data:`ENGINES` (see ``docs/architecture.md``).
"""

from __future__ import annotations

from collections.abc import Callable

from stickslip.cache import make_cache
from stickslip.errors import fail
from stickslip.results import Result
from stickslip.runs.overrides import RunSetup

__all__ = ["ENGINES", "FAST_METHODS", "METRIC_RUNS", "batch_engine", "check_engine", "check_supported", "compiled",
           "fast_method", "run", "run_metrics", "setup_for"]

#: The two compiled methods behind ``engine="fast"``.
FAST_METHODS = ("modal", "rk")


def fast_method(plant, top) -> str:
    """Which compiled engine runs ``top`` on ``plant``: ``"modal"`` or ``"rk"``.

    Parameters
    ----------
    plant : Plant
        The simulated plant.
    top : TopDrive
        Anything :func:`stickslip.sim.rk.loop_form` takes.

    Returns
    -------
    str
        ``"modal"`` when the loop form has no ``sat`` element and no realistic
        actuator (the modal engine propagates a linear closed loop exactly),
        else ``"rk"``.

    Raises
    ------
    StickslipInputError
        A top drive neither compiled engine takes (the message says to use
        ``engine='reference'``).
    """
    seen = _METHODS.get((id(plant), id(top)))
    if seen is not None and seen[0] is plant and seen[1] is top:  # the same (cached, immutable) objects
        return seen[2]
    from stickslip.control.contract import checked_loop_form as loop_form  # plain Python: no kernel loads here

    form = loop_form(plant, top)
    method = "modal" if form.sat_gain == 0 and not form.wrapped else "rk"
    _METHODS.put((id(plant), id(top)), (plant, top, method))
    return method


#: Decisions of :func:`fast_method` per plant and top-drive object (both kept alive by the entry, so
#: their ids are not reused while it is stored).
_METHODS = make_cache("runs.fast-method", 64)


def simulate_reference(setup: RunSetup) -> Result:
    """The reference engine on one run (tolerances from the setup)."""
    from stickslip.sim.hybrid import simulate_hybrid

    return simulate_hybrid(setup.plant, setup.law, setup.wob, setup.top, setup.duration, setup.dt_out, setup.x0,
                           rtol=setup.rtol, atol=setup.atol)


def compiled(plant, law, wob, top, duration: float, dt_out: float = 0.01, x0=None) -> Result:
    """One run on the compiled engine :func:`fast_method` picks (modal or Runge–Kutta).

    Parameters
    ----------
    plant, law, wob, top, duration, dt_out, x0
        As for :func:`stickslip.sim.hybrid.simulate_hybrid` (``duration``,
        ``dt_out`` [s]; ``wob`` a Schedule [N]).
    """
    if fast_method(plant, top) == "modal":
        from stickslip.sim.fast import simulate_fast

        return simulate_fast(plant, law, wob, top, duration, dt_out, x0)
    from stickslip.sim.rk import simulate_rk

    return simulate_rk(plant, law, wob, top, duration, dt_out=dt_out, x0=x0)


def simulate_compiled(setup: RunSetup) -> Result:
    """The compiled engine :func:`fast_method` picks, on one run."""
    return compiled(setup.plant, setup.law, setup.wob, setup.top, setup.duration, setup.dt_out, setup.x0)


def simulate_contact_engine(setup: RunSetup) -> Result:
    """Friction at every node (:func:`stickslip.well.engine.simulate_setup`; the setup carries the wellbore)."""
    from stickslip.well.engine import simulate_setup

    return simulate_setup(setup)


def simulate_contact_metrics(setup: RunSetup) -> Result:
    """A batch row's run on the contact engine (:func:`stickslip.well.engine.simulate_metrics`: the top and bit
    speeds on the output grid, not every node)."""
    from stickslip.well.engine import simulate_metrics

    return simulate_metrics(setup)


#: Engine name → ``simulate(setup) -> Result``.
ENGINES: dict[str, Callable[[RunSetup], Result]] = {
    "reference": simulate_reference,
    "fast": simulate_compiled,
    "contact": simulate_contact_engine,
}

#: Engine name → a run whose result holds at least what a batch row reads
#: (:func:`stickslip.runs.chunks.result_metrics` and the ``timeseries`` columns); engines not listed run
#: their :data:`ENGINES` function.
METRIC_RUNS: dict[str, Callable[[RunSetup], Result]] = {
    "contact": simulate_contact_metrics,
}


def check_engine(engine: str) -> str:
    """``engine`` if it is registered, else a :class:`StickslipInputError` naming the known ones."""
    if engine not in ENGINES:
        raise fail("engine", f"unknown engine (known: {', '.join(ENGINES)})", engine)
    return engine


def check_supported(setup: RunSetup, engine: str) -> None:
    """Refuse, before any run, a law or top drive the engine does not take (StickslipInputError)."""
    if check_engine(engine) == "fast":
        from stickslip.sim.laws_kernel import law_parameters

        law_parameters(setup.law)
        fast_method(setup.plant, setup.top)
    elif engine == "contact":
        from stickslip.well.engine import check_contact

        check_contact(setup)


def batch_engine(scenario) -> str:
    """The default engine of a batch of ``scenario``: ``"contact"`` where :func:`stickslip.simulate` would
    use it (a ``[well]`` table and no explicit ``simulation.engine``), else ``"fast"``."""
    from stickslip.api import default_engine

    return "contact" if default_engine(scenario) == "contact" else "fast"


def setup_for(scenario, params: dict[str, float], run_index: int = 0, engine: str = "fast") -> RunSetup:
    """:func:`~stickslip.runs.overrides.setup_run` for the named engine: on ``"contact"`` with the
    scenario's wellbore on the run's chain (``well_friction_scale`` applied).

    Raises
    ------
    StickslipInputError
        ``"contact"`` on a scenario without ``[well]`` (:func:`stickslip.well.spec.contact_needs_well`, through
        :func:`~stickslip.well.engine.contact_setup`); ``well_friction_scale`` on another engine.
    """
    from stickslip.runs.overrides import setup_run

    setup = setup_run(scenario, params, run_index)
    if engine == "contact":
        from stickslip.well.engine import contact_setup

        return contact_setup(scenario, setup, float(params.get("well_friction_scale", 1.0)))
    if "well_friction_scale" in params:
        raise fail("overrides.well_friction_scale", "needs the contact engine (a scenario with a [well] table)",
                   engine)
    return setup


def run(setup: RunSetup, engine: str = "reference") -> Result:
    """Simulate one :class:`RunSetup` on the named engine."""
    return ENGINES[check_engine(engine)](setup)


def run_metrics(setup: RunSetup, engine: str = "reference") -> Result:
    """One batch row's run of a :class:`RunSetup` on the named engine (:data:`METRIC_RUNS`, else :func:`run`)."""
    return METRIC_RUNS.get(check_engine(engine), ENGINES[engine])(setup)
