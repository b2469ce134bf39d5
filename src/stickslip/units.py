"""Field units in, SI out: ``"120 rpm"``, ``"5 in"``, ``"25 klbf"``, ``"10 kN*m"``.

Scenario and data files may give a quantity as a plain number (taken to be in
SI units) or as a string with a unit, parsed with :mod:`pint` and converted
once, at load time.
"""

from __future__ import annotations

import math

from stickslip.cache import cached
from stickslip.errors import fail

#: SI unit of each quantity kind used in scenario files.
SI_UNITS: dict[str, str] = {
    "time": "s",
    "length": "m",
    "inertia": "kg*m^2",
    "stiffness": "N*m/rad",
    "damping": "N*m*s/rad",
    "damping_per_length": "N*s/rad",
    "torque": "N*m",
    "force": "N",
    "speed": "rad/s",
    "pressure": "Pa",
    "density": "kg/m^3",
    "dimensionless": "dimensionless",
    "rate": "1/s",
    "torque_rate": "N*m/s",
    "acceleration": "rad/s^2",
}


def _is_plain_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@cached("units.registry", 1)
def registry():
    """The shared :class:`pint.UnitRegistry` (built on first use)."""
    import pint

    ureg = pint.UnitRegistry()
    ureg.define("klbf = 1000 * lbf")
    ureg.define("kft = 1000 * ft")
    ureg.define("ppg = pound / gallon")  # mud weight in pounds per US gallon (119.826 kg/m^3)
    return ureg


def to_si(value: object, kind: str, field: str) -> float:
    """Convert a number or a quantity string to a float in SI units.

    Parameters
    ----------
    value : float or str
        A number (already SI) or a string such as ``"120 rpm"``.
    kind : str
        Key of :data:`SI_UNITS` (``"speed"``, ``"torque"`` …).
    field : str
        Dotted field name, used in error messages.

    Returns
    -------
    float
        The value in the SI unit of ``kind``.

    Raises
    ------
    StickslipInputError
        Unparseable string, wrong dimension, or a non-finite number.
    """
    if isinstance(value, bool):
        raise fail(field, f"expected a number or a quantity in {SI_UNITS[kind]}", value)
    if isinstance(value, (int, float)):
        result = float(value)
    elif isinstance(value, str) and _is_plain_number(value):
        result = float(value)
    elif isinstance(value, str):
        ureg = registry()
        try:
            quantity = ureg.Quantity(value.strip())
        except Exception:
            raise fail(field, "cannot read this as a quantity with a unit", value) from None
        if not isinstance(quantity, ureg.Quantity):
            result = float(quantity)
        else:
            try:
                result = float(quantity.to(SI_UNITS[kind]).magnitude)
            except Exception:
                raise fail(field, f"needs a unit convertible to {SI_UNITS[kind]}", value) from None
    else:
        raise fail(field, f"expected a number or a quantity in {SI_UNITS[kind]}", value)
    if not math.isfinite(result):
        raise fail(field, "must be finite", value)
    return result
