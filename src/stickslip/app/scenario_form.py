"""The scenario behind the app's forms: a TOML table edited field by field, validated by the library.

The app keeps the scenario as the parsed TOML (a plain ``dict``) and rebuilds a
:class:`~stickslip.scenario.Scenario` from it with
:func:`~stickslip.scenario.scenario_from_dict` on every change, so a bad value
is refused with exactly the one-line message ``stickslip simulate`` gives for
the same file, and a saved file runs unchanged on the command line.
"""

from __future__ import annotations

import copy
import re
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from stickslip.errors import StickslipInputError

#: Controller presets offered by the app: label -> shipped scenario whose top-drive table is used.
PRESETS: dict[str, str] = {
    "paper": "paper-closed-loop",
    "paper-lqr": "paper-closed-loop-lqr",
    "smc": "paper-smc",
    "pi-stiff": "pi-stiff",
    "soft-pi": "soft-pi",
    "softspeed": "softspeed",
    "ztorque": "ztorque",
    "open-loop": "paper-open-loop",
}
#: Human names of the presets.
PRESET_LABELS: dict[str, str] = {
    "paper": "paper's proposal, gains (12)",
    "paper-lqr": "paper's proposal, LQR gains of (11)",
    "smc": "sliding mode",
    "pi-stiff": "stiff PI",
    "soft-pi": "soft PI",
    "softspeed": "SoftSpeed",
    "ztorque": "ZTorque",
    "open-loop": "open loop (constant top torque)",
}
#: Display unit of a bare number typed into a form field: kind -> (SI, field).
BARE_UNITS = {"force": ("kN", "klbf"), "speed": ("rad/s", "rpm"), "time": ("s", "s")}
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


@dataclass(frozen=True)
class Fields:
    """The app's form, as typed (strings; units optional).

    Attributes
    ----------
    wob : str
        Weight on bit: a quantity (``"97 kN"``, a bare number in the display unit)
        or a TOML schedule (``{ t = [...], value = [...] }``).
    wob_step_t, wob_step_to : str
        Optional step of the WOB: time [s] and new value (both empty: no step).
    reference : str
        Reference speed of the controller (bare number in rad/s or rpm).
    duration : str
        Simulated time [s].
    drive : str
        The ``[controller]`` or ``[top_drive]`` table as TOML.
    bit_rock : str
        The ``[bit_rock]`` table without ``wob``, as TOML.
    drillstring : str
        The ``[drillstring]`` table as TOML.
    """

    wob: str
    wob_step_t: str
    wob_step_to: str
    reference: str
    duration: str
    drive: str
    bit_rock: str
    drillstring: str


class FieldError(StickslipInputError):
    """A refused form value: the one-line message and the form field it belongs to.

    Parameters
    ----------
    message : str
        The one-line message.
    field : str, optional
        Form field (default: the one the message names, :func:`field_of`).
    """

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field or field_of(message)


def preset_table(name: str) -> dict[str, Any]:
    """The ``controller`` or ``top_drive`` table of a preset, as ``{"controller": {...}}``.

    Parameters
    ----------
    name : str
        A key of :data:`PRESETS`.
    """
    if name not in PRESETS:
        raise StickslipInputError(f"controller: unknown preset (known: {', '.join(PRESETS)}), got {name!r}")
    return copy.deepcopy(_preset(name))


@lru_cache(maxsize=None)
def _preset(name: str) -> dict[str, Any]:
    from stickslip.report.reproduce import scenario_path

    data = read_scenario_dict(scenario_path(PRESETS[name]))
    return {k: data[k] for k in ("controller", "top_drive") if k in data}


def read_scenario_dict(path) -> dict[str, Any]:
    """The parsed TOML of a scenario file (one-line errors, as the CLI)."""
    from stickslip.tomlfile import read_toml

    data, _ = read_toml(path, "scenario")
    return data


def dumps(table: dict[str, Any]) -> str:
    """TOML text of a table (``tomli_w``)."""
    import tomli_w

    return tomli_w.dumps(table)


def _value_text(value: Any) -> str:
    """A TOML value as a form shows it: strings bare, numbers as typed, tables inline."""
    if isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return repr(value)
    return _inline(value)


def _inline(value: Any) -> str:
    """A TOML value on one line (tables inline, so that a schedule such as ``{t = [...], value = [...]}`` fits a field)."""
    import json

    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(str(k))} = {_inline(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_inline(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    return json.dumps(str(value))  # a JSON string is a TOML basic string


def fields_from_dict(data: dict[str, Any]) -> Fields:
    """Fill the form from a scenario's parsed TOML.

    A two-point WOB schedule shows as a WOB with one step; longer schedules stay TOML.
    """
    rock = dict(data.get("bit_rock", {}))
    wob = rock.pop("wob", "")
    wob_text, step_t, step_to = _value_text(wob), "", ""
    if isinstance(wob, dict) and len(wob.get("t", [])) == 2 and len(wob.get("value", [])) == 2 and len(wob) == 2:
        t0 = wob["t"][0]
        if t0 in (0, 0.0) or (isinstance(t0, str) and re.match(r"^\s*0(\.0*)?\s*s?\s*$", t0)):
            wob_text, step_t, step_to = (_value_text(wob["value"][0]), _value_text(wob["t"][1]),
                                         _value_text(wob["value"][1]))
    drive = {k: data[k] for k in ("controller", "top_drive") if k in data}
    ref = drive.get("controller", {}).get("reference", "")
    sim = data.get("simulation", {})
    return Fields(wob=wob_text, wob_step_t=step_t, wob_step_to=step_to, reference=_value_text(ref),
                  duration=_value_text(sim.get("duration", "")), drive=dumps(drive), bit_rock=dumps(rock),
                  drillstring=dumps({"drillstring": data.get("drillstring", {})}))


def _quantity(text: str, kind: str, units: str, field: str) -> Any:
    """A typed value for the TOML: bare numbers get the display unit; ``{``/``[`` is TOML."""
    text = (text or "").strip()
    if not text:
        raise FieldError(f"{field}: needs a value, got ''")
    if text[0] in "{[":
        try:
            return tomllib.loads(f"x = {text}")["x"]
        except tomllib.TOMLDecodeError as err:
            raise FieldError(f"{field}: not a TOML value ({err}), got {text!r}") from None
    if _NUMBER.match(text):
        unit = BARE_UNITS[kind][0 if units == "si" else 1]
        return f"{text} {unit}"
    return text


def _table(text: str, field: str, keys: tuple[str, ...] | None) -> dict[str, Any]:
    try:
        table = tomllib.loads(text or "")
    except tomllib.TOMLDecodeError as err:
        raise FieldError(f"{field}: not valid TOML ({err})") from None
    unknown = [k for k in table if keys is not None and k not in keys]
    if unknown:
        raise FieldError(f"{field}: only the table(s) {', '.join(keys)} belong here, got {unknown[0]!r}")
    return table


def apply_fields(base: dict[str, Any], fields: Fields, units: str = "si") -> dict[str, Any]:
    """The scenario's TOML with the form's values put in (``base`` is not changed).

    Parameters
    ----------
    base : dict
        Parsed TOML of the scenario being edited (name, description, other tables kept).
    fields : Fields
        The form.
    units : {"si", "field"}
        Unit of bare numbers: kN and rad/s, or klbf and rpm.

    Raises
    ------
    FieldError
        A value that is not even TOML (the field named); the library checks the rest.
    """
    data = copy.deepcopy(base)
    drive = _table(fields.drive, "controller", ("controller", "top_drive"))
    if len(drive) != 1:
        raise FieldError("controller: give exactly one [controller] or [top_drive] table")
    data.pop("controller", None)
    data.pop("top_drive", None)
    data.update(drive)
    if "controller" in drive and (fields.reference or "").strip():
        drive["controller"]["reference"] = _quantity(fields.reference, "speed", units, "controller.reference")
    rock = _table(fields.bit_rock, "bit_rock", None)  # its keys are the library's to check
    string = _table(fields.drillstring, "drillstring", ("drillstring",))
    data["drillstring"] = string.get("drillstring", {})
    wob = _quantity(fields.wob, "force", units, "bit_rock.wob")
    step_t, step_to = (fields.wob_step_t or "").strip(), (fields.wob_step_to or "").strip()
    if step_t or step_to:
        t1 = _quantity(step_t, "time", units, "bit_rock.wob")
        to = _quantity(step_to, "force", units, "bit_rock.wob")
        wob = {"t": ["0 s", t1], "value": [wob, to]}
    data["bit_rock"] = {**rock, "wob": wob}
    sim = dict(data.get("simulation", {}))
    sim["duration"] = _quantity(fields.duration, "time", units, "simulation.duration")
    # what the app runs (the contact engine for a string in a [well]); `stickslip simulate` reproduces it exactly
    sim["engine"] = "contact" if data.get("well") is not None else "fast"
    data["simulation"] = sim
    return data


def with_drive(data: dict[str, Any], drive: dict[str, Any], reference: Any | None = None) -> dict[str, Any]:
    """The same plant under another top drive (``reference`` replaces the controller's, when given)."""
    out = copy.deepcopy(data)
    out.pop("controller", None)
    out.pop("top_drive", None)
    drive = copy.deepcopy(drive)
    if reference is not None and "controller" in drive:
        drive["controller"]["reference"] = reference
    out.update(drive)
    return out


def build(data: dict[str, Any], source: str):
    """Validate the TOML as ``stickslip simulate`` would (same messages, prefixed by ``source``).

    Returns
    -------
    Scenario
    """
    from stickslip.scenario import scenario_from_dict

    return scenario_from_dict(copy.deepcopy(data), source=source)


#: Message field prefix -> form field it marks.
FIELD_OF_PREFIX = (
    ("bit_rock.wob", "wob"),
    ("controller.reference", "reference"),
    ("simulation.duration", "duration"),
    ("simulation", "duration"),
    ("bit_rock", "bit_rock"),
    ("drillstring", "drillstring"),
    ("controller", "drive"),
    ("top_drive", "drive"),
    ("actuator", "drive"),
)


def field_of(message: str) -> str:
    """The form field a library message names (``"general"`` when none).

    Messages look like ``"<source>: bit_rock.wob: ..."``: the first dotted key wins.
    """
    for part in message.split(": ")[:3]:
        key = part.strip()
        for prefix, name in FIELD_OF_PREFIX:
            if key == prefix or key.startswith(prefix + ".") or key.startswith(prefix + "["):
                return name
    return "general"
