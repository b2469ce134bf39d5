"""The ``[well]`` scenario table: survey, casing shoe, hole, mud and friction factors.

Quantities are plain numbers (SI) or strings with a unit, as elsewhere in the
scenario; survey depths and angles also accept a unit for plain numbers
(``md_unit = "ft"``, ``angle_unit = "deg"``, the default).  Checks that need
another table (the string must fit in the hole, the string's pipe must fit in
the hole diameter) are made when the well is combined with the drillstring
(:func:`stickslip.well.model.well_from_scenario`).  See ``docs/wells.md``.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from stickslip.errors import StickslipInputError
from stickslip.units import registry
from stickslip.validation import Density, Force, Length, Speed, Time, Torque  # the shared SI field types


def contact_needs_well(field: str, engine: object, well: object, scenario: str | None) -> None:
    """Refuse engine ``"contact"`` (friction against the wellbore at every node) without a ``[well]`` table.

    The one check of the scenario validator (``simulation.engine``), of
    :meth:`~stickslip.scenario.Scenario.with_overrides` (``engine``), of sweep, map and robustness files
    (``engine``) and of the batch and engine entry points, in one message shape:
    ``<field>: 'contact' needs a scenario with a [well] table (got scenario '<name>')``.

    Parameters
    ----------
    field : str
        The key that asked for the engine (with the file's name in front where there is one).
    engine : object
        The engine asked for; anything but ``"contact"`` passes.
    well : object
        The scenario's ``[well]`` table (``WellSpec``), None when it has none.
    scenario : str or None
        The scenario's name (None: a run set up without its scenario, named as such in the message).

    Raises
    ------
    StickslipInputError
        ``engine == "contact"`` and ``well is None``.
    """
    if engine != "contact" or well is not None:
        return
    got = f"scenario {scenario!r}" if scenario is not None else "a run set up without a wellbore"
    raise StickslipInputError(f"{field}: 'contact' needs a scenario with a [well] table (got {got})")


def to_unit(value: Any, default_unit: str, target: str, field: str) -> float:
    """A number in ``default_unit`` or a quantity string, converted to ``target``.

    Parameters
    ----------
    value : float or str
        ``1500`` (taken in ``default_unit``) or ``"4921 ft"``.
    default_unit, target : str
        Pint unit names, e.g. ``"ft"``, ``"m"``, ``"deg"``, ``"rad"``.
    field : str
        Field name for the error message.

    Raises
    ------
    StickslipInputError
        Not a number, unreadable, wrong dimension or not finite.
    """
    ureg = registry()
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise StickslipInputError(f"{field}: expected a number or a quantity in {default_unit}, got {value!r}")
    try:
        if isinstance(value, str):
            try:
                quantity = float(value) * ureg(default_unit)
            except ValueError:
                quantity = ureg.Quantity(value.strip())
        else:
            quantity = float(value) * ureg(default_unit)
        result = float(quantity.to(target).magnitude)
    except Exception:
        raise StickslipInputError(f"{field}: needs a unit convertible to {target}, got {value!r}") from None
    if not math.isfinite(result):
        raise StickslipInputError(f"{field}: must be finite, got {value!r}")
    return result


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SurveySpec(_Strict):
    """Survey stations, inline (``md``, ``inclination``, ``azimuth``) or from a CSV ``file``."""

    md_unit: str = "m"
    angle_unit: str = "deg"
    md: list[Any] | None = None
    inclination: list[Any] | None = None
    azimuth: list[Any] | None = None
    file: str | None = None

    @field_validator("md_unit", "angle_unit")
    @classmethod
    def _unit(cls, value: str, info: ValidationInfo) -> str:
        target = "m" if info.field_name == "md_unit" else "rad"
        try:
            registry()(value).to(target)
        except Exception:
            raise ValueError(f"needs a unit convertible to {target}") from None
        return value

    @model_validator(mode="after")
    def _one_form(self) -> "SurveySpec":
        inline = [k for k in ("md", "inclination", "azimuth") if getattr(self, k) is not None]
        if self.file is not None and inline:
            raise ValueError(f"give either 'file' or the inline lists, got both (file and {', '.join(inline)})")
        if self.file is None and len(inline) != 3:
            missing = sorted({"md", "inclination", "azimuth"} - set(inline))
            raise ValueError(f"missing {', '.join(missing)} (or give a CSV 'file')")
        return self


class FrictionPair(_Strict):
    """Static and kinetic friction factors of one stretch of hole."""

    static: Annotated[float, Field(ge=0)]
    kinetic: Annotated[float, Field(ge=0)]

    @field_validator("kinetic")
    @classmethod
    def _kinetic(cls, value: float, info: ValidationInfo) -> float:
        static = info.data.get("static")
        if static is not None and value > static:
            raise ValueError(f"must not exceed 'static' ({static:g})")
        return value


class FrictionSpec(_Strict):
    """Friction factors of the string against the casing (above the shoe) and the open hole (below).

    ``threshold_speed`` [rad/s]: a node slides with the static factor up to this speed and with the
    kinetic one above it (Aarsnes & Shor 2018, ``o_thres = 1.5 rad/s`` in their open model); 0 (the
    default): kinetic as soon as it slips.
    """

    cased: FrictionPair
    open: FrictionPair
    threshold_speed: Annotated[Speed, Field(ge=0)] = 0.0


class WellSpec(_Strict):
    """The ``[well]`` table: the hole the string turns in."""

    survey: SurveySpec
    hole_depth: Annotated[Length, Field(gt=0)]
    shoe_depth: Annotated[Length, Field(ge=0)] = 0.0
    hole_diameter: Annotated[Length, Field(gt=0)] | None = None
    mud_density: Annotated[Density, Field(ge=0)] = 1000.0
    friction: FrictionSpec
    bit_depth: Annotated[Length, Field(gt=0)] | None = None
    wob: Annotated[Force, Field(ge=0)] | None = None
    bit_torque: Annotated[Torque, Field(ge=0)] | None = None
    rotary_speed: Annotated[Speed, Field(ge=0)] = 2.0 * math.pi  # 60 rpm
    element_length: Annotated[Length, Field(gt=0)] = 2.0
    normal_force: Literal["soft-string", "weight"] = "soft-string"
    time_step: Annotated[Time, Field(gt=0, le=0.01)] = 1e-3

    @field_validator("shoe_depth")
    @classmethod
    def _shoe(cls, value: float, info: ValidationInfo) -> float:
        hole = info.data.get("hole_depth")
        if hole is not None and value > hole:
            raise ValueError(f"must not be deeper than 'hole_depth' ({hole:g} m), got {value:g} m")
        return value

    @field_validator("bit_depth")
    @classmethod
    def _bit(cls, value: float | None, info: ValidationInfo) -> float | None:
        hole = info.data.get("hole_depth")
        if value is not None and hole is not None and value > hole * (1 + 1e-9):
            raise ValueError(f"must not be deeper than 'hole_depth' ({hole:g} m), got {value:g} m")
        return value


__all__ = ["FrictionPair", "FrictionSpec", "SurveySpec", "WellSpec", "contact_needs_well", "to_unit"]
