"""Scenario files: TOML in, validated objects out.

A scenario names a drillstring, a bit–rock law with its weight on bit, what
drives the top (a torque or a controller), the initial state and the run
settings.  Quantities are plain numbers in SI units or strings with a unit
(``"120 rpm"``, ``"5 in"``, ``"10 kN*m"``), converted once at load.  Every
refusal is a :class:`~stickslip.errors.StickslipInputError` whose one-line
message names the key and the value.  See ``docs/scenario-format.md``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import Discriminator, Field, Tag, ValidationError, model_validator

from stickslip.bitrock import Karnopp, Stribeck
from stickslip.errors import StickslipInputError, fail
from stickslip.model.drillstring import PAPER_TABLE1, PRESETS, Drillstring, four_section
from stickslip.model.statespace import Plant, plant
from stickslip.schedule import Schedule
from stickslip.tomlfile import read_toml
from stickslip.units import SI_UNITS
from stickslip.well.spec import WellSpec, contact_needs_well
from stickslip.validation import (  # noqa: F401  (re-exported: older imports from stickslip.scenario)
    _TAGS,
    Count,
    Damping,
    Density,
    Inertia,
    Length,
    NonNegative,
    Number,
    Positive,
    Pressure,
    Speed,
    Stiffness,
    Time,
    _keyed,
    _schedule,
    _si,
    _Strict,
    _SubKeyError,
    format_validation_error,
)

#: Largest output grid a scenario may ask for (points; see :mod:`stickslip.ranges`).
from stickslip.ranges import MAX_OUTPUT_POINTS  # noqa: E402


FOUR_SECTION_KEYS = tuple(PAPER_TABLE1)


class FourSectionSpec(_Strict):
    """The paper's rotary table / pipe / collar / bit string (Table 1 names)."""

    preset: Literal["paper", "paper-precise"] | None = None
    n_pipe: Annotated[Count, Field(ge=1, le=4096)] = 1
    J_r: Annotated[Inertia, Positive] | None = None
    J_p: Annotated[Inertia, Positive] | None = None
    J_c: Annotated[Inertia, Positive] | None = None
    J_b: Annotated[Inertia, Positive] | None = None
    k_p: Annotated[Stiffness, Positive] | None = None
    k_c: Annotated[Stiffness, Positive] | None = None
    k_b: Annotated[Stiffness, Positive] | None = None
    c_p: Annotated[Damping, NonNegative] | None = None
    c_c: Annotated[Damping, NonNegative] | None = None
    c_b: Annotated[Damping, NonNegative] | None = None
    d_r: Annotated[Damping, NonNegative] | None = None
    d_p: Annotated[Damping, NonNegative] | None = None
    d_c: Annotated[Damping, NonNegative] | None = None
    d_b: Annotated[Damping, NonNegative] | None = None

    @model_validator(mode="after")
    def _complete(self) -> "FourSectionSpec":
        if self.preset is None:
            for key in FOUR_SECTION_KEYS:
                if getattr(self, key) is None:
                    raise _SubKeyError(key, "missing value (give it, or name a preset)")
        return self

    def build(self) -> Drillstring:
        """The drillstring in SI units."""
        values = dict(PRESETS[self.preset]) if self.preset else {}
        values.update({k: getattr(self, k) for k in FOUR_SECTION_KEYS if getattr(self, k) is not None})
        return four_section(values, n_pipe=self.n_pipe, name=self.preset or "four-section")


class ChainSpec(_Strict):
    """A plain chain of any length ≥ 2, top first."""

    J: Annotated[list[Annotated[Inertia, Positive]], Field(min_length=2)]
    d: list[Annotated[Damping, NonNegative]]
    c: list[Annotated[Damping, NonNegative]]
    k: list[Annotated[Stiffness, Positive]]
    labels: list[str] | None = None

    @model_validator(mode="after")
    def _sizes(self) -> "ChainSpec":
        n = len(self.J)
        for key, size in (("d", n), ("c", n - 1), ("k", n - 1)):
            if len(getattr(self, key)) != size:
                raise _SubKeyError(key, f"needs {size} values for {n} elements, got {getattr(self, key)}")
        if self.labels is not None and len(self.labels) != n:
            raise _SubKeyError("labels", f"needs {n} names, got {self.labels}")
        return self

    def build(self) -> Drillstring:
        """The drillstring in SI units."""
        return Drillstring(
            J=np.array(self.J), d=np.array(self.d), c=np.array(self.c), k=np.array(self.k),
            labels=tuple(self.labels or ()), name="chain",
        )


class SectionSpec(_Strict):
    """One tubular section of a geometry-built string."""

    name: str = "section"
    length: Annotated[Length, Positive]
    od: Annotated[Length, Positive]
    id: Annotated[Length, NonNegative]
    shear_modulus: Annotated[Pressure, Positive]
    density: Annotated[Density, Positive]
    elements: Annotated[Count, Field(ge=1, le=4096)] = 10
    role: Literal["pipe", "heavy-weight", "collar", "bha-tool", "bit-sub"] | None = None  # default from id/od

    @model_validator(mode="after")
    def _bore(self) -> "SectionSpec":
        if self.id >= self.od:
            raise _SubKeyError("id", f"must be smaller than 'od' ({self.od:.10g} m), got {self.id:.10g} m")
        return self


class GeometryDampingSpec(_Strict):
    """Damping of a geometry-built string (see :mod:`stickslip.model.geometry`)."""

    local_per_length: Annotated[float, _si("damping_per_length"), NonNegative] = 0.0
    mutual_ratio: Annotated[Number, Field(ge=0, lt=1)] = 0.0
    top_drive: Annotated[Damping, NonNegative] = 0.0
    bit: Annotated[Damping, NonNegative] = 0.0


class GeometrySpec(_Strict):
    """A string described by its sections, top to bottom."""

    top_drive_inertia: Annotated[Inertia, Positive]
    bit_inertia: Annotated[Inertia, Positive]
    sections: Annotated[list[SectionSpec], Field(min_length=1)]
    damping: GeometryDampingSpec = GeometryDampingSpec()

    def build(self) -> Drillstring:
        """The lumped drillstring in SI units."""
        from stickslip.model.geometry import GeometryDamping, Section, build_string

        sections = [Section(**s.model_dump()) for s in self.sections]
        return build_string(
            sections,
            top_inertia=self.top_drive_inertia,
            bit_inertia=self.bit_inertia,
            damping=GeometryDamping(**self.damping.model_dump()),
        )


def _string_kind(value: Any) -> str:
    if isinstance(value, dict):
        if "sections" in value:
            return "geometry"
        if "J" in value:
            return "chain"
    return "four-section"


DrillstringSpec = Annotated[
    Union[
        Annotated[FourSectionSpec, Tag("four-section")],
        Annotated[ChainSpec, Tag("chain")],
        Annotated[GeometrySpec, Tag("geometry")],
    ],
    Discriminator(_string_kind),
]

BIT_ROCK_PRESETS = {"paper": {"R_b": 0.1556, "mu_s": 0.8, "mu_c": 0.5, "gamma_b": 0.9, "v_f": 1.0}}
LAW_KEYS = {"karnopp": ("R_b", "mu_s", "mu_c", "gamma_b", "v_f"), "stribeck": ("R_b", "mu_s", "mu_c", "v_s", "delta", "c_v")}


class BitRockSpec(_Strict):
    """Bit–rock law and weight on bit."""

    law: Literal["karnopp", "stribeck"] = "karnopp"
    preset: Literal["paper"] | None = None
    wob: Annotated[Schedule, _schedule("force")]
    R_b: Annotated[Length, Positive] | None = None
    mu_s: Annotated[Number, Positive] | None = None
    mu_c: Annotated[Number, Positive] | None = None
    gamma_b: Annotated[Number, NonNegative] | None = None
    v_f: Annotated[Speed, Positive] | None = None
    v_s: Annotated[Speed, Positive] | None = None
    delta: Annotated[Number, Positive] | None = None
    c_v: Annotated[Damping, NonNegative] | None = None
    phi: Annotated[Speed, Field(gt=0, le=1e-2)] | None = None

    @model_validator(mode="after")
    def _law(self) -> "BitRockSpec":
        if any(v <= 0 for v in self.wob.values):
            raise _SubKeyError("wob", f"must be > 0, got {list(self.wob.values)}")
        allowed = set(LAW_KEYS[self.law])
        for key in set(k for ks in LAW_KEYS.values() for k in ks) - allowed:
            if getattr(self, key) is not None:
                raise _SubKeyError(key, f"not a parameter of law '{self.law}', got {getattr(self, key)!r}")
        defaults = BIT_ROCK_PRESETS[self.preset] if self.preset else {}
        for key in LAW_KEYS[self.law]:
            if getattr(self, key) is None and key not in defaults and key not in ("c_v",):
                raise _SubKeyError(key, f"missing value (law '{self.law}')")
        return self

    def build(self):
        """The law object (parameters in SI)."""
        defaults = BIT_ROCK_PRESETS[self.preset] if self.preset else {}
        params = {}
        for key in LAW_KEYS[self.law]:
            value = getattr(self, key)
            if value is None:
                value = defaults.get(key)
            if value is not None:
                params[key] = value
        return {"karnopp": Karnopp, "stribeck": Stribeck}[self.law](**params)


class TopDriveSpec(_Strict):
    """Open-loop top-drive torque (constant or schedule)."""

    torque: Annotated[Schedule, _schedule("torque")]


class SimulationSpec(_Strict):
    """Run settings."""

    duration: Annotated[Time, Positive] = 100.0
    dt_out: Annotated[Time, Positive] = 0.01
    rtol: Annotated[Number, Field(gt=0, le=1e-3)] = 1e-8
    atol: Annotated[Number, Field(gt=0, le=1e-2)] = 1e-8
    #: ``"contact"`` (friction against the wellbore at every node) needs a ``[well]`` table, and is the
    #: default of a scenario with one that sets no engine (:func:`stickslip.api.default_engine`).
    engine: Literal["reference", "fast", "contact"] = "reference"

    @model_validator(mode="after")
    def _grid(self) -> "SimulationSpec":
        if self.dt_out > self.duration:
            raise _SubKeyError(
                "dt_out", f"must not be longer than 'duration' ({self.duration:.10g} s), got {self.dt_out:.10g} s"
            )
        if self.duration / self.dt_out > MAX_OUTPUT_POINTS:
            raise _SubKeyError(
                "dt_out",
                f"'duration'/'dt_out' asks for more than {MAX_OUTPUT_POINTS} output points, "
                f"got {self.duration:g} s / {self.dt_out:g} s",
            )
        return self


class ActuatorSpec(_Strict):
    """Realistic top drive (:class:`stickslip.sim.actuator.RealTopDrive`); defaults = ideal."""

    sample_time: Annotated[Time, Positive] | None = None
    noise_std: Annotated[Speed, NonNegative] = 0.0
    quantisation: Annotated[Speed, NonNegative] = 0.0
    delay: Annotated[Time, NonNegative] = 0.0
    torque_limit: Annotated[float, _si("torque"), Positive] | None = None
    rate_limit: Annotated[float, _si("torque_rate"), Positive] | None = None
    motor_tau: Annotated[Time, NonNegative] = 0.0
    inertia: Annotated[Inertia, NonNegative] = 0.0
    seed: int = 0

    @property
    def is_ideal(self) -> bool:
        """True when nothing departs from the ideal top drive."""
        return (
            self.sample_time is None and self.noise_std == 0 and self.quantisation == 0 and self.delay == 0
            and self.torque_limit is None and self.rate_limit is None and self.motor_tau == 0 and self.inertia == 0
        )


class InitialSpec(_Strict):
    """Initial state: the whole string turning rigidly at ``omega``, springs relaxed."""

    omega: Speed = 0.0


class OutputSpec(_Strict):
    """``[output]``: how the CLI shows this scenario's results (the library API stays in SI)."""

    #: ``"si"`` (rad/s, N·m, N, m) or ``"field"`` (rpm, kft·lbf, klbf, ft, Hz); ``--units`` wins.
    units: Literal["si", "field"] = "si"


class ScenarioSpec(_Strict):
    """The whole scenario file."""

    name: str = "scenario"
    description: str = ""
    simulation: SimulationSpec = SimulationSpec()
    drillstring: DrillstringSpec
    bit_rock: BitRockSpec
    top_drive: TopDriveSpec | None = None
    controller: dict[str, Any] | None = None
    actuator: ActuatorSpec = ActuatorSpec()
    initial: InitialSpec = InitialSpec()
    output: OutputSpec = OutputSpec()
    well: WellSpec | None = None
    estimator: dict[str, Any] | None = None  # settings of `stickslip estimate`, validated there

    @model_validator(mode="after")
    def _drive(self) -> "ScenarioSpec":
        if (self.top_drive is None) == (self.controller is None):
            got = "neither" if self.top_drive is None else "both"
            raise ValueError(f"give exactly one of [top_drive] (open-loop torque) or [controller], got {got}")
        contact_needs_well("simulation.engine", self.simulation.engine, self.well, self.name)
        return self


#: Run settings a scenario may override without editing its file (:meth:`Scenario.with_overrides`).
OVERRIDABLE = ("duration", "dt_out", "rtol", "atol", "engine")


class Overrides(dict):
    """The read-only run-setting overrides of a :class:`Scenario` (a ``dict`` for JSON and pickling).

    Use :meth:`Scenario.with_overrides` for a changed scenario.  Item
    assignment and :meth:`update` still work, with a :class:`DeprecationWarning`,
    for code written before scenarios were immutable; every other mutating
    method raises :class:`TypeError`.
    """

    def _deprecated(self, items: Mapping) -> None:
        warnings.warn("Scenario.overrides is read-only: use scenario.with_overrides(...) for a changed scenario",
                      DeprecationWarning, stacklevel=3)
        dict.update(self, items)

    def __setitem__(self, key: str, value: float) -> None:
        self._deprecated({key: value})

    def update(self, *args, **kwargs) -> None:  # type: ignore[override]
        """Deprecated: see :meth:`Scenario.with_overrides`."""
        self._deprecated(dict(*args, **kwargs))

    def _refuse(self, *args, **kwargs):
        raise TypeError("Scenario.overrides is read-only: use scenario.with_overrides(...)")

    __delitem__ = pop = popitem = clear = setdefault = __ior__ = _refuse

    def __reduce__(self):
        return (Overrides, (dict(self),))


def _checked_settings(current: Mapping, spec: "ScenarioSpec", changes: dict[str, Any]) -> dict[str, Any]:
    """Validated overrides (``changes`` on top of ``current``); messages name the setting."""
    for key in changes:
        if key not in OVERRIDABLE:
            raise fail(key, f"not a run setting that can be overridden (known: {', '.join(OVERRIDABLE)})", key)
    merged = {**current, **changes}
    sim = spec.simulation
    for key in ("duration", "dt_out", "rtol", "atol"):
        if key in merged:
            try:
                merged[key] = float(merged[key])
            except (TypeError, ValueError):
                raise fail(key, "must be a number", merged[key]) from None
            if not (math.isfinite(merged[key]) and merged[key] > 0):
                raise fail(key, "must be > 0", merged[key])
    duration = merged.get("duration", sim.duration)
    dt_out = merged.get("dt_out", sim.dt_out)
    if ("duration" in changes or "dt_out" in changes) and not dt_out <= duration:
        raise fail("dt_out", f"must be > 0 and <= duration ({duration} s)", dt_out)
    if ("duration" in changes or "dt_out" in changes) and duration / dt_out > MAX_OUTPUT_POINTS:
        raise fail("dt_out", f"duration/dt_out asks for more than {MAX_OUTPUT_POINTS} output points", dt_out)
    if "engine" in merged and merged["engine"] not in ("reference", "fast", "contact"):
        raise fail("engine", "must be 'reference', 'fast' or 'contact'", merged["engine"])
    contact_needs_well("engine", merged.get("engine"), spec.well, spec.name)
    return merged


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, in SI units (immutable: see :meth:`with_overrides`).

    Attributes
    ----------
    spec : ScenarioSpec
        The parsed file.
    string : Drillstring
        The drillstring model.
    law : BitRockLaw
        The bit–rock interaction.
    wob : Schedule
        Weight on bit [N].
    path : Path or None
        Where it was read from.
    overrides : Overrides
        Run settings replaced without editing the file (``duration``, ``dt_out``
        [s], ``rtol``, ``atol``, ``engine``); :attr:`duration`, :attr:`dt_out`,
        :attr:`rtol`, :attr:`atol`, :attr:`engine` and :meth:`to_dict` honour them.
    origin : str or None
        Name used in messages (the file name).
    """

    spec: ScenarioSpec
    string: Drillstring
    law: object
    wob: Schedule
    path: Path | None = None
    overrides: Overrides = field(default_factory=Overrides)
    origin: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.overrides, Overrides):
            object.__setattr__(self, "overrides", Overrides(_checked_settings({}, self.spec, dict(self.overrides))))

    def with_overrides(self, **settings: Any) -> "Scenario":
        """A new scenario with some run settings replaced (this one is unchanged).

        Parameters
        ----------
        **settings
            Any of :data:`OVERRIDABLE`: ``duration`` [s], ``dt_out`` [s],
            ``rtol``, ``atol`` [-], ``engine`` (``"reference"`` or ``"fast"``).
            ``None`` leaves a setting as it is.

        Raises
        ------
        StickslipInputError
            Unknown setting or bad value (the message names it).
        """
        changes = {k: v for k, v in settings.items() if v is not None}
        if not changes:
            return self
        return replace(self, overrides=Overrides(_checked_settings(self.overrides, self.spec, changes)))

    def _setting(self, key: str):
        value = self.overrides.get(key)
        return getattr(self.spec.simulation, key) if value is None else value

    @property
    def name(self) -> str:
        """Scenario name."""
        return self.spec.name

    @property
    def duration(self) -> float:
        """Simulated time [s] (the override, else ``simulation.duration``)."""
        return float(self._setting("duration"))

    @property
    def dt_out(self) -> float:
        """Output grid step [s] (the override, else ``simulation.dt_out``)."""
        return float(self._setting("dt_out"))

    @property
    def rtol(self) -> float:
        """Relative tolerance of the reference engine [-]."""
        return float(self._setting("rtol"))

    @property
    def atol(self) -> float:
        """Absolute tolerance of the reference engine."""
        return float(self._setting("atol"))

    @property
    def engine(self) -> str:
        """Engine setting of the scenario: ``"reference"``, ``"fast"`` or ``"contact"`` (see :func:`stickslip.api.default_engine`)."""
        return str(self._setting("engine"))

    def plant(self) -> Plant:
        """State-space model (5) of the scenario's drillstring (the controllers' design model)."""
        return plant(self.string)

    def simulated_string(self) -> Drillstring:
        """The string that is simulated: the model plus any extra top-drive inertia (``[actuator] inertia``)."""
        extra = self.spec.actuator.inertia
        if not extra:
            return self.string
        J = self.string.J.copy()
        J[0] += extra
        return replace(self.string, J=J)

    def initial_state(self) -> np.ndarray:
        """Initial plant state [rad/s, rad]."""
        x0 = np.zeros(self.string.n_states)
        x0[: self.string.n] = self.spec.initial.omega
        return x0

    def top_drive(self):
        """The top-drive input: a torque schedule or the scenario's controller."""
        from stickslip.sim.inputs import TorqueSchedule

        if self.spec.top_drive is not None:
            inner = TorqueSchedule(self.spec.top_drive.torque)
        else:
            from stickslip.control.factory import build_controller

            inner = build_controller(self.spec.controller, self.plant(), source=self.source)
        return self.wrap_actuator(inner)

    def wrap_actuator(self, inner):
        """Put the scenario's realistic top drive around a controller (no-op when ideal)."""
        act = self.spec.actuator
        if act.is_ideal or (act.inertia and act.model_copy(update={"inertia": 0.0}).is_ideal):
            return inner
        from stickslip.sim.actuator import RealTopDrive

        try:
            return RealTopDrive(
                inner,
                sample_time=act.sample_time,
                noise_std=act.noise_std,
                quantisation=act.quantisation,
                delay=act.delay,
                torque_limit=act.torque_limit if act.torque_limit is not None else math.inf,
                rate_limit=act.rate_limit if act.rate_limit is not None else math.inf,
                motor_tau=act.motor_tau,
                seed=act.seed,
            )
        except StickslipInputError as err:
            raise StickslipInputError(f"{self.source}: {err}") from None

    @property
    def source(self) -> str:
        """File name used in messages."""
        return self.origin or (self.path.name if self.path else self.name)

    def to_dict(self) -> dict[str, object]:
        """The SI parameters actually used, for summaries."""
        return {
            "name": self.name,
            "description": self.spec.description,
            "drillstring": self.string.to_dict(),
            "bit_rock": {**self.law.to_dict(), "wob_N": self.wob.to_dict()},
            "simulation": {
                "duration_s": self.duration,
                "dt_out_s": self.dt_out,
                "rtol": self.rtol,
                "atol": self.atol,
            },
            "initial": {"omega_rad_s": self.spec.initial.omega},
        }


def scenario_from_dict(data: dict[str, Any], source: str = "scenario", path: Path | None = None) -> Scenario:
    """Validate a scenario given as a dictionary (the parsed TOML).

    Parameters
    ----------
    data : dict
        Scenario content.
    source : str
        Name used at the start of error messages.
    path : Path, optional
        File the data came from.

    Raises
    ------
    StickslipInputError
        One line naming the key and the value.
    """
    try:
        spec = ScenarioSpec.model_validate(data)
    except ValidationError as err:
        raise StickslipInputError(format_validation_error(err, source)) from None
    from stickslip.ranges import check_scenario, check_string

    check_scenario(spec, source)  # plausible ranges: refuse outside hard, warn outside soft
    try:
        string = spec.drillstring.build()
        law = spec.bit_rock.build()
        check_string(string)
    except StickslipInputError as err:
        raise StickslipInputError(f"{source}: {err}") from None
    scenario = Scenario(spec=spec, string=string, law=law, wob=spec.bit_rock.wob, path=path, origin=source)
    if spec.controller is not None or not spec.actuator.is_ideal:
        scenario.top_drive()  # validate the controller and actuator sections now, not mid-run
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    Scenario

    Raises
    ------
    StickslipInputError
        Missing or unreadable file, invalid TOML, or invalid content.
    """
    path = Path(path)
    data, source = read_toml(path, "scenario")
    return scenario_from_dict(data, source=source, path=path)


__all__ = ["OVERRIDABLE", "Overrides", "Scenario", "ScenarioSpec", "load_scenario", "scenario_from_dict", "SI_UNITS"]
