"""Per-run parameter overrides: one scenario, one set of values → everything one simulation needs.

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
``well_friction_scale`` factor on every wellbore friction factor of the ``[well]`` (cased and open,
                       static and kinetic) [-]; contact engine only
=====================  ==============================================================

``delay_s`` and ``noise_rad_s`` need sampled-data control: when the scenario's
``[actuator]`` has no ``sample_time``, :data:`DEFAULT_SAMPLE_TIME` is used for
those runs.  The noise seed of run ``i`` is the scenario's seed + ``i``.

The scale factors change the plant only: the scenario's controller stays
designed on the nominal string (model mismatch), as on a real rig.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Iterable

import numpy as np

from stickslip.control.factory import build_controller
from stickslip.errors import fail
from stickslip.model.statespace import plant
from stickslip.schedule import Schedule
from stickslip.sim.inputs import TorqueSchedule
from stickslip.validation import schedule_of

__all__ = [
    "DEFAULT_SAMPLE_TIME", "PARAMETERS", "STRUCTURAL", "ZERO_OK", "RunSetup", "check_overrides", "noise_seed",
    "run_drive", "run_law", "run_wob", "setup_run",
]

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
    "well_friction_scale": "factor on every wellbore friction factor of the [well] [-] (contact engine)",
}

#: Controller period used for delay/noise overrides when the scenario gives none [s].
DEFAULT_SAMPLE_TIME = 0.01

#: Parameters that may be zero.
ZERO_OK = ("gamma_b", "delay_s", "noise_rad_s", "well_friction_scale")

#: Parameters that change the simulated plant or the controller (a new compiled model per value).
STRUCTURAL = ("inertia_scale", "stiffness_scale", "damping_scale", "delay_s", "noise_rad_s")

_SCALES = (("inertia_scale", "inertia"), ("stiffness_scale", "stiffness"), ("damping_scale", "damping"))


@dataclass(frozen=True)
class RunSetup:
    """Everything one simulation needs, overrides applied (SI units).

    Attributes
    ----------
    plant : Plant
        The simulated plant (scale overrides applied).
    law : BitRockLaw
        Bit–rock law (friction overrides applied).
    wob : Schedule
        Weight on bit [N].
    top : TopDrive
        Torque schedule or controller, inside the realistic top drive when there is one.
    x0 : ndarray
        Initial plant state [rad/s, rad].
    duration, dt_out : float
        Run length and output step [s].
    rtol, atol : float
        Tolerances of the reference engine.
    """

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
        if arr.size == 0:
            raise fail(f"overrides.{name}", "needs at least one value", list(arr))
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
    spec = scenario.spec.model_copy(update={"actuator": act.model_copy(update=update)})
    return replace(scenario, spec=spec).wrap_actuator


def _simulated_string(scenario, params: dict[str, float]):
    string = scenario.simulated_string()
    if not any(key in params for key, _ in _SCALES):
        return string
    return string.scaled(**{arg: params.get(key, 1.0) for key, arg in _SCALES})


def setup_run(scenario, params: dict[str, float], run_index: int = 0) -> RunSetup:
    """Apply one set of overrides to a scenario.

    Parameters
    ----------
    scenario : Scenario
        Its run settings (``duration``, ``dt_out``, tolerances) include its
        :meth:`~stickslip.scenario.Scenario.with_overrides`.
    params : dict
        Parameter name → value (see :data:`PARAMETERS`); empty for the scenario as it is.
    run_index : int
        Index of the run in its batch (noise seed offset).

    Raises
    ------
    StickslipInputError
        A parameter the scenario cannot take (e.g. ``torque_top_Nm`` with a controller).
    """
    spec = scenario.spec
    law, wob = run_law(scenario, params), run_wob(scenario, params)
    if spec.controller is not None:
        if "torque_top_Nm" in params:
            raise fail("overrides.torque_top_Nm", "is for open-loop scenarios; this one has a [controller]", scenario.name)
        ctrl_spec = dict(spec.controller)
        if "omega_ref_rad_s" in params:
            ctrl_spec["reference"] = float(params["omega_ref_rad_s"])
        inner = build_controller(ctrl_spec, scenario.plant(), source=scenario.source)
    else:
        if "omega_ref_rad_s" in params:
            raise fail("overrides.omega_ref_rad_s", "needs a scenario with a [controller]", scenario.name)
        inner = TorqueSchedule(run_drive(scenario, params))
    return RunSetup(
        plant=plant(_simulated_string(scenario, params)),
        law=law,
        wob=wob,
        top=_actuated(scenario, params, run_index)(inner),
        x0=scenario.initial_state(),
        duration=scenario.duration,
        dt_out=scenario.dt_out,
        rtol=scenario.rtol,
        atol=scenario.atol,
    )


def run_law(scenario, params: dict[str, float]):
    """The bit-rock law of one run (friction overrides applied)."""
    law = scenario.law
    changes = {}
    for key, name in (("mu_static", "mu_s"), ("mu_coulomb", "mu_c"), ("gamma_b", "gamma_b")):
        if key in params:
            if not hasattr(law, name):
                raise fail(f"overrides.{key}", f"law '{law.to_dict()['law']}' has no parameter {name}", params[key])
            changes[name] = float(params[key])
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
        return schedule_of("speed").func(spec.controller["reference"])
    if "torque_top_Nm" in params:
        return Schedule.constant(params["torque_top_Nm"])
    return spec.top_drive.torque


def noise_seed(scenario, params: dict[str, float], run_index: int) -> int:
    """The sensor-noise seed of one run, as :func:`setup_run` sets it."""
    seed = int(scenario.spec.actuator.seed)
    return seed + run_index if ("delay_s" in params or "noise_rad_s" in params) else seed
