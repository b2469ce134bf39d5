"""Field units in, SI out (stickslip.units.to_si) against hand-computed values.

Exact definitions used for the expected values:
1 in = 0.0254 m, 1 ft = 0.3048 m, 1 lb = 0.45359237 kg,
1 lbf = 4.4482216152605 N, 1 rev = 2 pi rad, 1 min = 60 s.
"""

from __future__ import annotations

import math

import pytest

from stickslip.errors import StickslipInputError
from stickslip.units import SI_UNITS, to_si

IN, FT, LB, LBF = 0.0254, 0.3048, 0.45359237, 4.4482216152605

CONVERSIONS = [
    ("120 rpm", "speed", 120 * 2 * math.pi / 60),  # = 4 pi rad/s
    ("5 in", "length", 5 * IN),  # 0.127 m
    ("25 klbf", "force", 25_000 * LBF),  # 111 205.54 N
    ("10 kN*m", "torque", 1.0e4),
    ("9000 ft", "length", 9000 * FT),  # 2743.2 m
    ("80 GPa", "pressure", 80e9),
    ("2782.25 kg*m^2", "inertia", 2782.25),
    ("6864 lb*ft^2", "inertia", 6864 * LB * FT**2),
    ("7400 ft*lbf", "torque", 7400 * FT * LBF),
    ("515 ft*lbf/rad", "stiffness", 515 * FT * LBF),
    ("100 ft*lbf*s/rad", "damping", 100 * FT * LBF),
    ("2 min", "time", 120.0),
    ("20 ms", "time", 0.02),
    ("1 kft", "length", 1000 * FT),
    ("7850 kg/m^3", "density", 7850.0),
    ("62.4 lb/ft^3", "density", 62.4 * LB / FT**3),
    ("10.5 ppg", "density", 10.5 * LB / (231 * IN**3)),  # mud weight: pounds per US gallon (231 in^3), 1 258 kg/m^3
    ("10.5 lb/gal", "density", 10.5 * LB / (231 * IN**3)),
    ("1 rad/s", "speed", 1.0),
    ("90 deg/s", "speed", math.pi / 2),
    ("50 %", "dimensionless", 0.5),
    ("  5 in  ", "length", 5 * IN),
]


@pytest.mark.parametrize("text, kind, expected", CONVERSIONS, ids=[c[0].strip() for c in CONVERSIONS])
def test_quantity_strings_convert_to_si(text, kind, expected):
    value = to_si(text, kind, "field")
    assert isinstance(value, float)
    assert value == pytest.approx(expected, rel=1e-12)


def test_headline_values_by_number():
    assert to_si("120 rpm", "speed", "f") == pytest.approx(4 * math.pi, rel=1e-14)
    assert to_si("5 in", "length", "f") == pytest.approx(0.127, rel=1e-14)
    assert to_si("25 klbf", "force", "f") == pytest.approx(111205.5403815125, rel=1e-12)
    assert to_si("9000 ft", "length", "f") == pytest.approx(2743.2, rel=1e-14)


@pytest.mark.parametrize("kind", sorted(SI_UNITS))
def test_one_si_unit_is_one(kind):
    assert to_si(f"1 {SI_UNITS[kind]}" if kind != "dimensionless" else "1", kind, "f") == pytest.approx(1.0)


@pytest.mark.parametrize(
    "value, kind, expected",
    [
        (930, "inertia", 930.0),
        (0.1556, "length", 0.1556),
        (-3.5, "torque", -3.5),
        (0, "speed", 0.0),
        (97347, "force", 97347.0),
        (1e-6, "speed", 1e-6),
    ],
)
def test_plain_numbers_are_taken_as_si(value, kind, expected):
    result = to_si(value, kind, "f")
    assert isinstance(result, float) and result == expected


@pytest.mark.parametrize(
    "text, expected",
    [("-1", -1.0), ("1e3", 1000.0), (" 2.5 ", 2.5), ("0", 0.0), ("+7", 7.0), ("-0.25", -0.25)],
)
@pytest.mark.parametrize("kind", ["inertia", "length", "time"])
def test_numeric_strings_are_plain_numbers(text, expected, kind):
    assert to_si(text, kind, "f") == expected


@pytest.mark.parametrize(
    "value, kind, unit",
    [
        ("5 m", "inertia", "kg*m^2"),
        ("5 kg", "stiffness", "N*m/rad"),
        ("10 kN", "torque", "N*m"),
        ("3 s", "length", "m"),
        ("100 rpm", "time", "s"),
        ("1 m", "dimensionless", "dimensionless"),
        ("25 klbf", "pressure", "Pa"),
    ],
)
def test_wrong_dimension_names_field_and_value(value, kind, unit):
    with pytest.raises(StickslipInputError) as info:
        to_si(value, kind, "drillstring.J_r")
    message = str(info.value)
    assert message.startswith("drillstring.J_r: ")
    assert f"convertible to {unit}" in message
    assert repr(value) in message
    assert "\n" not in message


@pytest.mark.parametrize("value", [True, False])
def test_bools_are_refused(value):
    with pytest.raises(StickslipInputError) as info:
        to_si(value, "inertia", "drillstring.J_b")
    assert str(info.value).startswith("drillstring.J_b: ")
    assert f"got {value!r}" in str(info.value)


@pytest.mark.parametrize("value", [None, [1.0], {"value": 1.0}, (1, 2)], ids=["None", "list", "dict", "tuple"])
def test_other_types_are_refused(value):
    with pytest.raises(StickslipInputError, match=r"^bit_rock\.wob: expected a number"):
        to_si(value, "force", "bit_rock.wob")


@pytest.mark.parametrize("value", ["abc", "", "5 furlongs per fortnight squared^", "12 zorks"])
def test_unreadable_strings_are_refused(value):
    with pytest.raises(StickslipInputError) as info:
        to_si(value, "length", "sections[0].od")
    assert str(info.value).startswith("sections[0].od: ")
    assert repr(value) in str(info.value)


@pytest.mark.parametrize(
    "value", [float("nan"), float("inf"), -float("inf"), "nan", "inf", "nan kg*m^2", "-inf kg*m^2"],
    ids=["nan", "inf", "-inf", "'nan'", "'inf'", "'nan kg*m^2'", "'-inf kg*m^2'"],
)
def test_non_finite_values_are_refused(value):
    with pytest.raises(StickslipInputError, match=r"^drillstring\.J_r: must be finite, got "):
        to_si(value, "inertia", "drillstring.J_r")
