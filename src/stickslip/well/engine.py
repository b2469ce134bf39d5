r"""The contact engine behind ``stickslip simulate`` for a scenario with a ``[well]`` table.

:func:`wellbore_contact` turns the scenario's well and string into a
:class:`~stickslip.sim.contact.ContactString`: the soft-string normal force on
every node (:func:`stickslip.well.nodes.node_friction`, rotating on bottom when
the bit is, else off bottom; ``normal_force = "weight"`` keeps only the weight
term, Aarsnes & Shor 2018, eq. 6), static ``μ_s N r`` and kinetic ``μ_k N r``
per node with the threshold speed of ``[well.friction]``, and on bottom the
bit law on the bit node (Karnopp: ``S = μ_s W R``, ``K = μ_c W R``, fall rate
``γ_b / v_f``; Stribeck: fall rate ``1 / v_s`` with its exponent ``δ``, the
viscous ``c_v`` as a bit damper).  The wellbore share of the bit node (half an element
of collar) follows the bit law's velocity weakening there.

:func:`simulate_setup` runs :func:`stickslip.sim.contact.simulate_contact` on
a :class:`ContactSetup` (a :class:`~stickslip.runs.overrides.RunSetup` that
also carries the wellbore) and returns a :class:`~stickslip.results.Result`
with the columns, bit events, phases and peaks of the other engines, so every
metric and output works unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from fractions import Fraction

import numpy as np

from stickslip.errors import StickslipInputError, fail
from stickslip.results import BASE_COLUMNS, Event, Phase, Result
from stickslip.runs.overrides import RunSetup
from stickslip.well.spec import contact_needs_well

__all__ = ["ContactRun", "ContactSetup", "MAX_NODE_VALUES", "MAX_STEP", "MIN_STEPS_PER_PERIOD", "STEPS_PER_PERIOD",
           "check_contact", "contact_setup", "default_step", "friction_schedule", "simulate_metrics", "simulate_setup",
           "time_step", "wellbore_contact"]

#: Longest time step of the contact engine [s] (first order; 1 ms is within 3 % of 0.2 ms on Well A).
MAX_STEP = 1e-3

#: Steps per fundamental period of the default step: backward Euler damps a mode of period T by the ratio
#: ``zeta_h ~ pi h / T``, here <= 0.3 % (what 1 ms gives a field string of ~600 m or more, T >= 1 s).
STEPS_PER_PERIOD = 1000

#: Fewest steps per fundamental period a given ``[well] time_step`` may leave: below, ``zeta_h > 0.15`` and the
#: numerical decay ``exp(-2 pi^2 h / T)`` removes over 60 % of a free oscillation per period.
MIN_STEPS_PER_PERIOD = 20

#: Most node values one run records per array (speeds, angles, states: ~160 MB each).
MAX_NODE_VALUES = 20_000_000


@dataclass(frozen=True)
class ContactSetup(RunSetup):
    """A :class:`~stickslip.runs.overrides.RunSetup` plus the wellbore friction of every node.

    Attributes
    ----------
    contact : stickslip.sim.contact.ContactString
        The chain and its friction (built by :func:`wellbore_contact`).
    md : ndarray
        Measured depth of every node [m].
    on_bottom : bool
        Whether the bit law acts on the bit node.
    time_step : float
        Largest step of the implicit scheme [s].
    friction : stickslip.sim.contact.FrictionSchedule or None
        The node friction at each value of a WOB schedule (None: constant).
    """

    contact: object = None
    md: np.ndarray | None = None
    on_bottom: bool = False
    time_step: float = MAX_STEP
    friction: object = None


@dataclass
class ContactRun(Result):
    """A :class:`~stickslip.results.Result` of the contact engine, with the speed of every node.

    Attributes
    ----------
    node_md : ndarray, shape (n,)
        Measured depth of each node [m] (0 at the top drive).
    node_omega : ndarray, shape (len(t), n)
        Speed of every node on the output grid [rad/s].
    """

    node_md: np.ndarray = field(default_factory=lambda: np.zeros(0))
    node_omega: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


def _bit_law(law, wob: float, where: str) -> tuple[float, float, float, float, float]:
    """Static and kinetic bit torque [N·m], fall rate [s/rad], viscous damper [N·m·s/rad] and fall exponent [-]
    of the bit law."""
    family = law.to_dict()["law"]
    if family == "karnopp":
        return law.static_torque(wob), law.mu_c * wob * law.R_b, law.gamma_b / law.v_f, 0.0, 1.0
    if family == "stribeck":
        return law.static_torque(wob), law.mu_c * wob * law.R_b, 1.0 / law.v_s, law.c_v, float(law.delta)
    raise fail(f"{where}bit_rock.law", "the contact engine takes the karnopp or stribeck law", family)


#: The well and sections of a scenario (``well_from_scenario`` reads the survey), per scenario object.
_WELLS = None


def _well(scenario):
    """:func:`stickslip.well.model.well_from_scenario`, once per scenario object."""
    global _WELLS
    from stickslip.cache import make_cache
    from stickslip.well.model import well_from_scenario

    if _WELLS is None:
        _WELLS = make_cache("well.wells", 16)
    seen = _WELLS.get(id(scenario))
    if seen is not None and seen[0] is scenario:
        return seen[1]
    well = well_from_scenario(scenario)
    _WELLS.put(id(scenario), (scenario, well))
    return well


#: Node friction of a scenario's well per (scenario, WOB, bit torque, friction factor scale): a batch builds it
#: once per distinct case instead of once per run.
_NODE_FRICTION = None


def _node_friction(scenario, on: bool, wob: float, bit_torque: float, scale: float):
    """:func:`stickslip.well.nodes.node_friction` of the scenario's well (friction factors times ``scale``), cached."""
    global _NODE_FRICTION
    from dataclasses import replace

    from stickslip.cache import make_cache
    from stickslip.well.model import Friction
    from stickslip.well.nodes import node_friction

    if _NODE_FRICTION is None:
        _NODE_FRICTION = make_cache("well.node-friction", 64)
    key = (id(scenario), on, float(wob), float(bit_torque), float(scale))
    seen = _NODE_FRICTION.get(key)
    if seen is not None and seen[0] is scenario:
        return seen[1]
    well, sections = _well(scenario)
    if scale != 1.0:
        f = well.friction
        well = replace(well, friction=Friction(f.cased_static * scale, f.cased_kinetic * scale,
                                               f.open_static * scale, f.open_kinetic * scale))
    spec = scenario.spec.well
    capstan = spec.normal_force == "soft-string"
    if on:
        nf = node_friction(well, sections, "rotating_on_bottom", wob=wob, bit_torque=bit_torque,
                           max_length=spec.element_length, capstan=capstan)
    else:
        nf = node_friction(well, sections, "rotating_off_bottom", max_length=spec.element_length, capstan=capstan)
    _NODE_FRICTION.put(key, (scenario, nf))
    return nf


def _node_tables(scenario, law, wob: float, scale: float):
    """Static and kinetic torque of every node [N·m] at one weight on bit, the bit's fall rate and damper,
    the node depths and whether the bit is on bottom."""
    src = f"{scenario.source}: "
    well, _ = _well(scenario)
    on = well.on_bottom
    spec = scenario.spec.well
    if not on:
        nf = _node_friction(scenario, False, 0.0, 0.0, scale)
        return nf.static_torque.copy(), nf.kinetic_torque.copy(), None, nf.md, False
    S_b, K_b, rate, c_v, power = _bit_law(law, wob, src)
    tb = spec.bit_torque if spec.bit_torque is not None else K_b
    nf = _node_friction(scenario, True, wob, tb, scale)
    S, K = nf.static_torque.copy(), nf.kinetic_torque.copy()
    S[-1] += S_b
    K[-1] += K_b
    return S, K, (rate, c_v, power), nf.md, True


def wellbore_contact(scenario, string, law=None, wob=None, friction_scale: float = 1.0):
    """The chain ``string`` with the scenario's wellbore friction on every node (and the bit law on bottom).

    Parameters
    ----------
    scenario : stickslip.scenario.Scenario
        With a ``[well]`` table and the geometry form of ``[drillstring]``.
    string : Drillstring
        The simulated chain (its nodes are the geometry's: ``sum(elements) + 1``).
    law : BitRockLaw, optional
        Bit law (default the scenario's).
    wob : Schedule, optional
        Weight on bit [N] (default the scenario's); the friction is that of its first value (t = 0);
        :func:`friction_schedule` gives the rest.
    friction_scale : float
        Factor on every wellbore friction factor (cased and open, static and kinetic) [-].

    Returns
    -------
    (ContactString, ndarray, bool)
        The contact chain, the node depths [m] and whether the bit is on bottom.
    """
    from stickslip.sim.contact import ContactString

    law = scenario.law if law is None else law
    wob = scenario.wob if wob is None else wob
    _, sections = _well(scenario)
    if string.n != sum(s.elements for s in sections) + 1:
        raise fail("drillstring", "the contact engine needs the chain of the sections", string.n)
    S, K, bit, md, on = _node_tables(scenario, law, float(wob.values[0]), friction_scale)
    decay = np.full(S.size, np.inf)
    power = np.ones(S.size)
    threshold = np.full(S.size, float(scenario.spec.well.friction.threshold_speed))
    d = np.asarray(string.d, dtype=float).copy()
    if on:
        decay[-1] = bit[0]
        power[-1] = bit[2]
        threshold[-1] = 0.0
        d[-1] += bit[1]
    cs = ContactString(J=string.J, k=string.k, c=string.c, d=d, static=S, kinetic=K, decay=decay,
                       threshold=threshold, power=power)
    return cs, md, on


def friction_schedule(scenario, law, wob, friction_scale: float = 1.0, duration: float = math.inf):
    """The node friction at every value of a WOB schedule (bit on bottom), or None when it does not change.

    The bit law's static and kinetic torque (``μ_s W R``, ``μ_c W R``) and the soft-string normal force
    along the string (the tension depends on the WOB) are those of the WOB held from each switching time on.

    Returns
    -------
    stickslip.sim.contact.FrictionSchedule or None
    """
    from stickslip.sim.contact import FrictionSchedule

    well, _ = _well(scenario)
    times = [t for t in wob.times if t < duration]
    if not well.on_bottom or wob.is_constant or len(times) < 2:
        return None
    rows = [_node_tables(scenario, law, float(wob(t)), friction_scale)[:2] for t in times]
    return FrictionSchedule(times=np.array(times, float), static=np.array([r[0] for r in rows]),
                            kinetic=np.array([r[1] for r in rows]))


def contact_setup(scenario, setup: RunSetup, friction_scale: float = 1.0) -> ContactSetup:
    """``setup`` with the wellbore of ``scenario`` on the setup's (possibly scaled) chain.

    Parameters
    ----------
    scenario : Scenario
        With a ``[well]`` table (else refused: :func:`stickslip.well.spec.contact_needs_well`).
    setup : RunSetup
        One run (:func:`stickslip.runs.overrides.setup_run`): its chain, law, WOB schedule and top drive.
    friction_scale : float
        Factor on every wellbore friction factor [-] (the batch parameter ``well_friction_scale``).
    """
    contact_needs_well("engine", "contact", scenario.spec.well, scenario.name)
    cs, md, on = wellbore_contact(scenario, setup.plant.string, setup.law, setup.wob, friction_scale)
    sched = friction_schedule(scenario, setup.law, setup.wob, friction_scale, setup.duration)
    base = {f.name: getattr(setup, f.name) for f in fields(RunSetup)}
    return ContactSetup(**base, contact=cs, md=md, on_bottom=on, time_step=_run_step(scenario, setup.plant.string),
                        friction=sched)


def _fundamental_period(string) -> float:
    """Period [s] of the first elastic mode of the chain with free ends (its fastest low mode), inf if none."""
    from stickslip.model.geometry import first_elastic_frequency

    if string.n < 2:
        return math.inf
    w1 = first_elastic_frequency(string.J, string.k)
    return 2.0 * math.pi / w1 if w1 > 0 else math.inf


def default_step(string) -> float:
    """The contact engine's step when ``[well] time_step`` is not given [s]: ``min(1 ms, T_1 / 1000)``.

    ``T_1`` is the period of the chain's first elastic mode with free ends
    (:func:`stickslip.model.geometry.first_elastic_frequency`).  Backward Euler adds the damping ratio
    ``~ pi h / T_1`` to that mode (and less to the slower ones), so :data:`STEPS_PER_PERIOD` steps per period
    keep it below 0.3 %.  Field strings (``T_1 >= 1 s``: ~600 m of drill pipe or more) keep 1 ms; a laboratory rod
    (``T_1 ~ 0.1 s``) gets ~0.1 ms, without which the numerical damping can remove its stick-slip cycle.
    """
    return min(MAX_STEP, _fundamental_period(string) / STEPS_PER_PERIOD)


def _run_step(scenario, string) -> float:
    """The step of one run: the given ``[well] time_step`` (refused if too coarse for the chain) or :func:`default_step`."""
    spec = scenario.spec.well
    if "time_step" not in spec.model_fields_set:
        return default_step(string)
    period = _fundamental_period(string)
    if spec.time_step * MIN_STEPS_PER_PERIOD > period:
        raise fail(f"{scenario.source}: well.time_step", f"leaves fewer than {MIN_STEPS_PER_PERIOD} steps in the "
                   f"string's fundamental period ({period:.4g} s); at most {period / MIN_STEPS_PER_PERIOD:.3g} s, "
                   f"or omit it for the default {default_step(string):.3g} s", f"{spec.time_step:g} s")
    return float(spec.time_step)


def time_step(dt_out: float, largest: float, sample_time: float = 0.0) -> float:
    """The largest step <= ``largest`` that divides ``dt_out`` and a controller ``sample_time`` [s].

    The implicit scheme acts at step boundaries only, so the output grid and every sample instant of a
    sampled top drive must be step boundaries: ``h = g / ceil(g / largest)`` with ``g`` the largest
    time that divides both (``dt_out`` alone without sampling).

    Raises
    ------
    StickslipInputError
        ``dt_out`` and ``sample_time`` have no common divisor of at least 1 µs.
    """
    g = Fraction(dt_out).limit_denominator(10**9)
    if sample_time > 0:
        ts = Fraction(sample_time).limit_denominator(10**9)
        g = Fraction(math.gcd(g.numerator * ts.denominator, ts.numerator * g.denominator),
                     g.denominator * ts.denominator)
        if g < Fraction(1, 10**6):
            raise fail("actuator.sample_time", f"the contact engine steps on a grid dividing both the sample time "
                       f"and dt_out ({dt_out:g} s); they have no common divisor >= 1 us", f"{sample_time:g} s")
    g = float(g)
    return g / max(1, math.ceil(g / largest - 1e-9))


def _phases(events: list[Event], omega_bit: np.ndarray, t: np.ndarray) -> list[Phase]:
    """Mode intervals of the bit covering ``[0, t_end]`` from its events and the grid speeds."""
    def mode_after(tt: float) -> str:
        i = min(int(np.searchsorted(t, tt + 1e-12)), t.size - 1)
        return "slip+" if omega_bit[i] >= 0 else "slip-"

    mode = "stick" if omega_bit[0] == 0.0 else ("slip+" if omega_bit[0] > 0 else "slip-")
    phases, t0 = [], 0.0
    for ev in events:
        new = "stick" if ev.kind == "stick" else (mode_after(ev.t) if ev.kind == "slip" else
                                                   ("slip-" if mode == "slip+" else "slip+"))
        if new != mode:
            phases.append(Phase(t0, ev.t, mode))
            t0, mode = ev.t, new
    phases.append(Phase(t0, float(t[-1]), mode))
    return phases


def _peaks(t: np.ndarray, w: np.ndarray) -> list[tuple[float, float]]:
    """Local maxima of the bit speed while slipping forward, on the grid (parabolic refinement), that pass
    the other engines' prominence filter (:func:`stickslip.sim.common.prominent_peaks`)."""
    from stickslip.sim.common import prominent_peaks

    i = np.flatnonzero((w[1:-1] > w[:-2]) & (w[1:-1] >= w[2:]) & (w[1:-1] > 0)) + 1
    out = []
    for j in i:
        a, b, c = w[j - 1], w[j], w[j + 1]
        den = a - 2 * b + c
        off = 0.5 * (a - c) / den if den != 0 else 0.0
        out.append((float(t[j] + off * (t[1] - t[0])), float(b - 0.25 * (a - c) * off)))
    return prominent_peaks(out, t, w)


def _bit_torque(setup: ContactSetup, omega: np.ndarray, phi: np.ndarray, wob_t: np.ndarray) -> np.ndarray:
    """The bit–rock torque on the grid [N·m]: the law while slipping, the holding torque while stuck; 0 off bottom."""
    if not setup.on_bottom:
        return np.zeros(omega.shape[0])
    law, cs = setup.law, setup.contact
    wb = omega[:, -1]
    slip = np.array([law.slip_torque(abs(x), w, math.copysign(1.0, x)) for x, w in zip(wb, wob_t)])
    hold = cs.k[-1] * (phi[:, -2] - phi[:, -1]) + cs.c[-1] * omega[:, -2]
    cap = np.array([law.static_torque(w) for w in wob_t])
    return np.where(wb == 0.0, np.clip(hold, -cap, cap), slip)


def check_contact(setup) -> object:
    """Refuse (one line) a setup the contact engine cannot run; returns the top drive's ``LoopForm``."""
    if not isinstance(setup, ContactSetup) or setup.contact is None:
        contact_needs_well("engine", "contact", None, None)
    top = setup.top
    loop = getattr(top, "loop_form", None)
    if loop is None:
        raise StickslipInputError(f"engine: the contact engine does not support the top drive {type(top).__name__!r}")
    form = loop(setup.plant)
    time_step(setup.dt_out, setup.time_step, float(form.sample_time) if form.wrapped else 0.0)
    n = setup.contact.n
    points = int(round(setup.duration / setup.dt_out)) + 1
    # also for a batch row (simulate_metrics records two nodes): a row is refused where its single run is
    if points * n > MAX_NODE_VALUES:
        raise fail("simulation.dt_out", f"the contact engine records all {n} nodes: {points} grid points x {n} "
                   f"nodes exceed {MAX_NODE_VALUES:.0e} values; use a coarser dt_out", f"{setup.dt_out:g} s")
    return form


def _kernel_run(setup: ContactSetup, record: str, form=None):
    """:func:`stickslip.sim.contact.simulate_contact` on ``setup`` recording ``record`` (``"all"`` or ``"ends"``),
    with the top drive's loop ``form`` from :func:`check_contact` (made here when not given); returns the
    kernel's result, the bit's events and the run's ``meta``."""
    from stickslip.sim.contact import simulate_contact

    form = check_contact(setup) if form is None else form
    top = setup.top
    h = time_step(setup.dt_out, setup.time_step, float(form.sample_time) if form.wrapped else 0.0)
    n = setup.contact.n
    x0 = np.asarray(setup.x0, dtype=float)
    z0 = np.asarray(top.initial_state(), dtype=float) if (form.n_inner or form.wrapped) else None
    phi0 = np.concatenate([[0.0], -np.cumsum(x0[n:])])  # twists θ_i − θ_{i+1} of the plant state
    res = simulate_contact(setup.contact, form, setup.duration, dt=h, dt_out=setup.dt_out, omega0=x0[:n], z0=z0,
                           friction=setup.friction, phi0=phi0, record=record)
    events = [Event(tt, kind) for tt, node, kind in res.events if node == n - 1]
    meta = {"engine": "contact", "method": "implicit time stepping, set-valued friction at every node",
            "dt_s": h, "dt_out_s": float(setup.dt_out), "duration_s": float(res.t[-1]), "nodes": n,
            "on_bottom": bool(setup.on_bottom), "solves_per_step": float(res.iterations["mean"]),
            "node_events": len(res.events)}
    return res, events, meta


def simulate_setup(setup: ContactSetup) -> Result:
    """One run of the contact engine on a :class:`ContactSetup` (the ``"contact"`` engine of ``ENGINES``).

    A realistic top drive (``[actuator]``) acts at the step boundaries: the step divides its sample time
    (:func:`time_step`).

    Returns
    -------
    Result
        Columns of the other engines (top and bit speed, top torque, bit torque, WOB, the controller's
        columns), the bit's events and phases, the bit-speed peaks; ``meta`` holds the step, the node
        count and the active-set solves per step (a :class:`ContactRun`, with the speed of every node).
    """
    res, events, meta = _kernel_run(setup, "all")
    n = setup.contact.n
    t, w, phi = res.t, res.omega, res.phi
    wob_t = setup.wob.at(t).astype(float)
    x = np.empty((t.size, 2 * n - 1))  # the plant state [ω, twists], filled in place (no temporaries)
    x[:, :n] = w
    np.subtract(phi[:, :-1], phi[:, 1:], out=x[:, n:])
    columns = dict(zip(BASE_COLUMNS, (t, w[:, 0].copy(), w[:, -1].copy(), res.torque_top,
                                      _bit_torque(setup, w, phi, wob_t), wob_t)))
    columns.update(setup.top.columns(t, res.z, x))
    return ContactRun(t=t, columns=columns, states=x, controller_states=res.z, events=events,
                      phases=_phases(events, w[:, -1], t), peaks=_peaks(t, w[:, -1]), meta=meta,
                      node_md=np.asarray(setup.md, dtype=float), node_omega=w)


def _reference_columns(top, form) -> list[str] | None:
    """Names of the top drive's extra columns that are its reference schedule (``linear_columns`` kind
    ``"reference"``; none for an open-loop torque schedule), or None when they are not known without the
    full state (a top drive without ``linear_columns``)."""
    if form.kind == "torque":
        return []
    spec = getattr(top, "linear_columns", None)
    if spec is None:
        return None
    return [name for name, kind in spec().items() if isinstance(kind, str) and kind == "reference"]


def simulate_metrics(setup: ContactSetup) -> Result:
    """One run of the contact engine for a batch row: the output grid holds only what the row reads.

    The kernel records the speeds of the top and bit nodes instead of the speed and angle of every node
    (:func:`stickslip.sim.contact.simulate_contact`, ``record="ends"``); the steps, events, top torque and
    top-drive states are the same arithmetic as :func:`simulate_setup`, and the bit's events, phases and
    peaks are built by the same functions, so :func:`stickslip.runs.chunks.result_metrics` gives the same
    floats on either result.  A top drive whose reference column is not known without the plant state (no
    ``linear_columns``, e.g. a realistic top drive) runs :func:`simulate_setup` instead.

    Returns
    -------
    Result
        Columns ``t_s``, ``omega_top_rad_s``, ``omega_bit_rad_s``, ``torque_top_Nm``, ``wob_N`` and the
        reference ``omega_ref_rad_s`` of a controller (no bit torque, no plant states); events, phases,
        peaks and ``meta`` as :func:`simulate_setup` (``meta["record"] = "ends"``).
    """
    form = check_contact(setup)
    refs = _reference_columns(setup.top, form)
    if refs is None:
        return simulate_setup(setup)
    res, events, meta = _kernel_run(setup, "ends", form)
    t, w = res.t, res.omega
    wb = w[:, 1].copy()
    columns = {"t_s": t, "omega_top_rad_s": w[:, 0].copy(), "omega_bit_rad_s": wb, "torque_top_Nm": res.torque_top,
               "wob_N": setup.wob.at(t).astype(float)}
    if refs:
        r = form.schedule.at(t).astype(float)
        columns.update({name: r for name in refs})
    return Result(t=t, columns=columns, states=None, controller_states=res.z, events=events,
                  phases=_phases(events, wb, t), peaks=_peaks(t, wb), meta={**meta, "record": "ends"})
