"""Bad input is refused with one line naming the key and the value (CLI contract).

Every case starts from the shipped template ``scenarios/paper-open-loop.toml``,
mutates the parsed dictionary, writes it back to TOML with the small local
serialiser below and runs ``stickslip simulate`` in-process.  Each refusal
must: exit with code 2, print exactly one line on stderr starting with
``error:`` that contains the dotted key and the offending value, print no
traceback and create no output folder.
"""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path
from typing import Any, Callable

import pytest

from stickslip.cli import main
from stickslip.errors import StickslipInputError
from stickslip.scenario import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "scenarios" / "paper-open-loop.toml"


# --------------------------------------------------------------------------- TOML writer


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{escaped}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _toml_key(key: str) -> str:
    bare = key and all(c.isalnum() or c in "_-" for c in key)
    return key if bare else _toml_value(key)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def toml_dumps(data: dict[str, Any], prefix: str = "") -> str:
    """Serialise nested dicts of str/float/int/bool/list (tables and arrays of tables)."""
    lines: list[str] = []
    tables: list[tuple[str, Any]] = []
    for key, value in data.items():
        if isinstance(value, dict) or _is_table_array(value):
            tables.append((key, value))
        else:
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    text = "".join(line + "\n" for line in lines)
    for key, value in tables:
        name = f"{prefix}{_toml_key(key)}"
        if isinstance(value, dict):
            text += f"\n[{name}]\n" + toml_dumps(value, name + ".")
        else:
            for item in value:
                text += f"\n[[{name}]]\n" + toml_dumps(item, name + ".")
    return text


def template() -> dict[str, Any]:
    """A fresh parsed copy of the shipped template scenario."""
    return tomllib.loads(TEMPLATE.read_text(encoding="utf-8"))


def test_toml_writer_round_trips_the_template():
    data = template()
    assert tomllib.loads(toml_dumps(data)) == data


def test_toml_writer_round_trips_special_values():
    data = {
        "a": float("nan"), "b": float("inf"), "c": -float("inf"), "s": 'q"u\\o',
        "t": {"u": [1, 2.5, "x"], "v": {"w": True}},
        "arr": [{"x": 1}, {"x": 2, "y": {"z": "deep"}}],
    }
    back = tomllib.loads(toml_dumps(data))
    assert math.isnan(back["a"]) and back["b"] == math.inf and back["c"] == -math.inf
    assert back["s"] == data["s"] and back["t"] == data["t"] and back["arr"] == data["arr"]


# --------------------------------------------------------------------------- helpers

CHAIN = {"J": [900.0, 2800.0, 470.0], "d": [400.0, 0.0, 50.0], "c": [140.0, 180.0], "k": [700.0, 900.0]}
SECTION = {
    "name": "pipe", "length": "2000 m", "od": "5 in", "id": "4.276 in",
    "shear_modulus": "79.3 GPa", "density": "7850 kg/m^3", "elements": 4,
}
GEOMETRY = {"top_drive_inertia": "500 kg*m^2", "bit_inertia": 50.0, "sections": [SECTION]}


def set_in(path: str, value: Any) -> Callable[[dict], None]:
    """Mutation: set ``a.b.c`` (creating nothing but the last key)."""
    *parents, last = path.split(".")

    def mutate(data: dict) -> None:
        node = data
        for key in parents:
            node = node[key]
        node[last] = copy.deepcopy(value)

    return mutate


def drop(path: str) -> Callable[[dict], None]:
    """Mutation: delete ``a.b.c``."""
    *parents, last = path.split(".")

    def mutate(data: dict) -> None:
        node = data
        for key in parents:
            node = node[key]
        del node[last]

    return mutate


def string(spec: dict) -> Callable[[dict], None]:
    """Mutation: replace the whole [drillstring] table."""
    return set_in("drillstring", spec)


def section(**changes: Any) -> Callable[[dict], None]:
    """Mutation: a geometry string whose second section has ``changes`` (None drops a key)."""
    collar = {**SECTION, "name": "collar", "length": "200 m", "od": "6.5 in", "id": "2.8125 in", **changes}
    collar = {k: v for k, v in collar.items() if v is not None}
    return string({**GEOMETRY, "sections": [SECTION, collar]})


def run_cli(capsys, args: list[str]) -> tuple[int, str, str]:
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_refused(code: int, out: str, err: str, *needles: str) -> str:
    """The one-line refusal contract; returns the line."""
    assert code == 2, (code, out, err)
    assert "Traceback" not in out + err
    assert err.endswith("\n") and err.count("\n") == 1, f"not exactly one line: {err!r}"
    line = err.rstrip("\n")
    assert line.startswith("error: "), line
    for needle in needles:
        assert needle in line, f"{needle!r} not in {line!r}"
    return line


# --------------------------------------------------------------------------- scenario content cases

# (id, mutation, texts the one line must contain: the key and the value)
CASES = [
    # unknown keys
    ("unknown-top-level", set_in("colour", "red"), ["colour: unknown key", "'red'"]),
    ("unknown-nested", set_in("drillstring.J_x", 12.5), ["drillstring.J_x: unknown key", "12.5"]),
    ("unknown-bit-rock", set_in("bit_rock.wobb", "97 kN"), ["bit_rock.wobb: unknown key", "'97 kN'"]),
    ("unknown-simulation", set_in("simulation.durations", 7), ["simulation.durations: unknown key", "got 7"]),
    ("unknown-section-key", section(colour="blue"), ["drillstring.sections[1].colour: unknown key", "'blue'"]),
    # missing values
    ("missing-J_b-no-preset", drop("drillstring.J_b"), ["drillstring.J_b: missing value", "preset"]),
    ("missing-k_c-no-preset", drop("drillstring.k_c"), ["drillstring.k_c: missing value"]),
    ("missing-wob", drop("bit_rock.wob"), ["bit_rock.wob: missing value"]),
    ("missing-mu_s", drop("bit_rock.mu_s"), ["bit_rock.mu_s: missing value", "karnopp"]),
    ("missing-section-od", section(od=None), ["drillstring.sections[1].od: missing value"]),
    # wrong types
    ("string-for-inertia", set_in("drillstring.J_r", "abc"), ["drillstring.J_r:", "got 'abc'"]),
    ("list-for-scalar", set_in("drillstring.J_r", [930.0, 1.0]), ["drillstring.J_r:", "got [930.0, 1.0]"]),
    ("bool-for-inertia", set_in("drillstring.J_p", True), ["drillstring.J_p:", "got True"]),
    ("string-for-count", set_in("drillstring.n_pipe", "many"), ["drillstring.n_pipe:", "got 'many'"]),
    ("bool-for-count", set_in("drillstring.n_pipe", True), ["drillstring.n_pipe:", "got True"]),
    ("string-for-table", set_in("drillstring", "paper"), ["drillstring: expected a table", "got 'paper'"]),
    ("int-for-name", set_in("name", 5), ["name:", "got 5"]),
    ("list-for-wob", set_in("bit_rock.wob", [1e5, 2e5]), ["bit_rock.wob:", "got [100000.0, 200000.0]"]),
    ("bad-law-name", set_in("bit_rock.law", "coulomb"), ["bit_rock.law:", "got 'coulomb'"]),
    ("param-of-other-law", set_in("bit_rock.delta", 2.0), ["bit_rock.delta: not a parameter of law 'karnopp'", "2.0"]),
    # NaN and inf
    ("nan-inertia", set_in("drillstring.J_r", float("nan")), ["drillstring.J_r: must be finite", "got nan"]),
    ("inf-stiffness", set_in("drillstring.k_p", float("inf")), ["drillstring.k_p: must be finite", "got inf"]),
    ("minus-inf-damping", set_in("drillstring.c_b", -float("inf")), ["drillstring.c_b: must be finite", "got -inf"]),
    ("nan-string-inertia", set_in("drillstring.J_c", "nan kg*m^2"), ["drillstring.J_c: must be finite", "'nan kg*m^2'"]),
    ("inf-string-stiffness", set_in("drillstring.k_b", "inf N*m/rad"), ["drillstring.k_b: must be finite", "'inf N*m/rad'"]),
    ("nan-wob", set_in("bit_rock.wob", float("nan")), ["bit_rock.wob: must be finite", "got nan"]),
    ("nan-mu", set_in("bit_rock.mu_s", float("nan")), ["bit_rock.mu_s: must be finite", "got nan"]),
    ("nan-duration", set_in("simulation.duration", float("nan")), ["simulation.duration: must be finite", "got nan"]),
    ("nan-rtol", set_in("simulation.rtol", float("nan")), ["simulation.rtol: must be finite", "got nan"]),
    ("inf-torque", set_in("top_drive.torque", "inf kN*m"), ["top_drive.torque: must be finite", "'inf kN*m'"]),
    # non-positive inertia / stiffness (and other signs)
    ("zero-inertia", set_in("drillstring.J_r", 0), ["drillstring.J_r:", "greater than 0", "got 0"]),
    ("negative-inertia", set_in("drillstring.J_c", -750.0), ["drillstring.J_c:", "greater than 0", "got -750.0"]),
    ("negative-inertia-unit", set_in("drillstring.J_b", "-5 kg*m^2"), ["drillstring.J_b:", "greater than 0", "'-5 kg*m^2'"]),
    ("zero-stiffness", set_in("drillstring.k_b", 0.0), ["drillstring.k_b:", "greater than 0", "got 0.0"]),
    ("negative-stiffness-string", set_in("drillstring.k_p", "-698.06"), ["drillstring.k_p:", "greater than 0", "'-698.06'"]),
    ("negative-damping", set_in("drillstring.c_p", -1.5), ["drillstring.c_p:", "greater than or equal to 0", "got -1.5"]),
    ("zero-wob", set_in("bit_rock.wob", 0), ["bit_rock.wob: must be > 0", "[0.0]"]),
    ("zero-duration", set_in("simulation.duration", 0), ["simulation.duration:", "greater than 0", "got 0"]),
    ("zero-n_pipe", set_in("drillstring.n_pipe", 0), ["drillstring.n_pipe:", "greater than or equal to 1", "got 0"]),
    # wrong unit dimension
    ("length-for-inertia", set_in("drillstring.J_r", "5 m"), ["drillstring.J_r: needs a unit convertible to kg*m^2", "'5 m'"]),
    ("mass-for-stiffness", set_in("drillstring.k_p", "5 kg"), ["drillstring.k_p: needs a unit convertible to N*m/rad", "'5 kg'"]),
    ("length-for-wob", set_in("bit_rock.wob", "5 m"), ["bit_rock.wob: needs a unit convertible to N", "'5 m'"]),
    ("force-for-torque", set_in("top_drive.torque", "10 kN"), ["top_drive.torque: needs a unit convertible to N*m", "'10 kN'"]),
    ("speed-for-duration", set_in("simulation.duration", "100 rpm"), ["simulation.duration: needs a unit convertible to s", "'100 rpm'"]),
    ("length-for-speed", set_in("initial.omega", "3 m"), ["initial.omega: needs a unit convertible to rad/s", "'3 m'"]),
    # chain form
    ("chain-one-element", string({"J": [100.0], "d": [1.0], "c": [], "k": []}), ["drillstring.J:", "at least 2", "got [100.0]"]),
    ("chain-short-d", string({**CHAIN, "d": [400.0, 0.0]}), ["drillstring.d: needs 3 values for 3 elements", "[400.0, 0.0]"]),
    ("chain-long-c", string({**CHAIN, "c": [140.0, 180.0, 1.0]}), ["drillstring.c: needs 2 values for 3 elements", "[140.0, 180.0, 1.0]"]),
    ("chain-short-k", string({**CHAIN, "k": [700.0]}), ["drillstring.k: needs 2 values for 3 elements", "[700.0]"]),
    ("chain-labels", string({**CHAIN, "labels": ["top", "bit"]}), ["drillstring.labels: needs 3 names", "['top', 'bit']"]),
    ("chain-negative-J", string({**CHAIN, "J": [900.0, -2800.0, 470.0]}), ["drillstring.J[1]:", "greater than 0", "-2800.0"]),
    ("chain-bad-k-unit", string({**CHAIN, "k": [700.0, "9 kg"]}), ["drillstring.k[1]: needs a unit convertible", "'9 kg'"]),
    # geometry form
    ("geometry-id-equals-od", section(id="6.5 in"), ["drillstring.sections[1].id: must be smaller than 'od'", "0.1651 m"]),
    ("geometry-id-above-od", section(od="4 in", id="5 in"), ["drillstring.sections[1].id: must be smaller than 'od' (0.1016 m)", "got 0.127 m"]),
    ("geometry-zero-length", section(length="0 ft"), ["drillstring.sections[1].length:", "greater than 0", "'0 ft'"]),
    ("geometry-no-sections", string({**GEOMETRY, "sections": []}), ["drillstring.sections:", "at least 1", "got []"]),
    ("geometry-bad-ratio", string({**GEOMETRY, "damping": {"mutual_ratio": 1.5}}), ["drillstring.damping.mutual_ratio:", "got 1.5"]),
    # WOB schedules
    ("wob-decreasing-times", set_in("bit_rock.wob", {"t": [0.0, 5.0, 3.0], "value": [1e5, 9e4, 8e4]}),
     ["bit_rock.wob.t: times must increase strictly", "[0.0, 5.0, 3.0]"]),
    ("wob-repeated-time", set_in("bit_rock.wob", {"t": [0.0, 5.0, 5.0], "value": [1e5, 9e4, 8e4]}),
     ["bit_rock.wob.t: times must increase strictly", "[0.0, 5.0, 5.0]"]),
    ("wob-first-time-not-zero", set_in("bit_rock.wob", {"t": ["1 s", "5 s"], "value": [1e5, 9e4]}),
     ["bit_rock.wob.t: the first time must be 0", "got 1.0"]),
    ("wob-unequal-lengths", set_in("bit_rock.wob", {"t": [0.0, 5.0], "value": [1e5]}),
     ["bit_rock.wob: needs equally many times and values", "(2, 1)"]),
    ("wob-bad-value", set_in("bit_rock.wob", {"t": [0.0, 5.0], "value": ["97 kN", "abc"]}),
     ["bit_rock.wob.value[1]:", "got 'abc'"]),
    ("wob-bad-time-unit", set_in("bit_rock.wob", {"t": [0.0, "5 m"], "value": [1e5, 9e4]}),
     ["bit_rock.wob.t[1]: needs a unit convertible to s", "'5 m'"]),
    ("wob-extra-key", set_in("bit_rock.wob", {"t": [0.0], "value": [1e5], "ramp": 1}),
     ["bit_rock.wob:", "exactly the keys 't' and 'value'"]),
    # drive
    ("top-drive-and-controller", set_in("controller", {"law": "pi"}),
     ["exactly one of [top_drive]", "[controller]", "got both"]),
    ("neither-top-drive-nor-controller", drop("top_drive"),
     ["exactly one of [top_drive]", "[controller]", "got neither"]),
    # run settings
    ("dt_out-longer-than-duration", set_in("simulation.dt_out", "200 s"),
     ["simulation.dt_out: must not be longer than 'duration' (100 s)", "200 s"]),
    ("too-many-output-points", set_in("simulation.dt_out", 1e-9), ["simulation.dt_out:", "output points", "1e-09"]),
    ("contact-engine-without-a-well", set_in("simulation.engine", "contact"),
     ["simulation.engine: 'contact' needs a scenario with a [well] table", "(got scenario 'paper-open-loop')"]),
    ("unknown-engine", set_in("simulation.engine", "implicit"), ["simulation.engine:", "'contact'", "implicit"]),
]


@pytest.mark.parametrize("mutate, needles", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_scenario_is_refused_in_one_line(tmp_path, capsys, mutate, needles):
    data = template()
    mutate(data)
    path = tmp_path / "bad.toml"
    path.write_text(toml_dumps(data), encoding="utf-8")
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(capsys, ["simulate", str(path), "--out", str(out)])
    line = assert_refused(code, stdout, stderr, *needles)
    assert line.startswith("error: bad.toml: "), line
    assert stdout == ""
    assert not out.exists()


def test_template_itself_runs(tmp_path, capsys):
    """Control: the serialised, unmutated template is accepted and writes --out."""
    path = tmp_path / "good.toml"
    path.write_text(toml_dumps(template()), encoding="utf-8")
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(capsys, ["simulate", str(path), "--out", str(out), "--duration", "1"])
    assert code == 0, stderr
    assert stderr == ""
    assert (out / "timeseries.csv").is_file()


@pytest.mark.parametrize(
    "drillstring",
    [
        {"preset": "paper"},  # J_b and the rest come from the preset
        {"preset": "paper", "J_b": "500 kg*m^2"},
        CHAIN,
        GEOMETRY,
    ],
    ids=["preset-only", "preset-override", "chain", "geometry"],
)
def test_valid_drillstring_forms_are_accepted(drillstring):
    """Controls for the cases above: the same forms, correctly filled in, load."""
    data = template()
    data["drillstring"] = copy.deepcopy(drillstring)
    scenario = scenario_from_dict(data, source="ok.toml")
    assert scenario.string.n >= 2


def test_preset_override_is_used():
    data = template()
    data["drillstring"] = {"preset": "paper", "J_b": "500 kg*m^2"}
    assert scenario_from_dict(data).string.J[-1] == pytest.approx(500.0)


def test_library_raises_the_same_message():
    """scenario_from_dict raises StickslipInputError with the line the CLI prints."""
    data = template()
    data["drillstring"]["J_r"] = "5 m"
    with pytest.raises(StickslipInputError) as info:
        scenario_from_dict(data, source="lib.toml")
    assert str(info.value) == "lib.toml: drillstring.J_r: needs a unit convertible to kg*m^2, got '5 m'"


# --------------------------------------------------------------------------- files


def test_directory_instead_of_file(tmp_path, capsys):
    folder = tmp_path / "adir.toml"
    folder.mkdir()
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(capsys, ["simulate", str(folder), "--out", str(out)])
    assert_refused(code, stdout, stderr, str(folder), "directory")
    assert not out.exists()


def test_directory_through_the_library(tmp_path):
    folder = tmp_path / "adir.toml"
    folder.mkdir()
    with pytest.raises(StickslipInputError, match="cannot read scenario file") as info:
        load_scenario(folder)
    assert str(folder) in str(info.value) and "\n" not in str(info.value)


def test_invalid_utf8(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(TEMPLATE.read_bytes().replace(b'name = "paper-open-loop"', b'name = "caf\xe9"'))
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(capsys, ["simulate", str(path), "--out", str(out)])
    assert_refused(code, stdout, stderr, str(path), "UTF-8")
    assert not out.exists()


def test_missing_file(tmp_path, capsys):
    path = tmp_path / "nowhere.toml"
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(capsys, ["simulate", str(path), "--out", str(out)])
    assert_refused(code, stdout, stderr, str(path), "not found")
    assert not out.exists()


@pytest.mark.parametrize(
    "text, where",
    [
        ('name = "x"\n[simulation\nduration = 1\n', "line 2"),
        ('name = \n', "line 1"),
        ('[drillstring]\nJ_r = 1\nJ_r = 2\n', "line 3"),
    ],
    ids=["unclosed-table", "no-value", "duplicate-key"],
)
def test_invalid_toml(tmp_path, capsys, text, where):
    path = tmp_path / "broken.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(capsys, ["simulate", str(path), "--out", str(out)])
    assert_refused(code, stdout, stderr, "broken.toml: invalid TOML", where)
    assert not out.exists()


# --------------------------------------------------------------------------- flags

FLAG_CASES = [
    ("duration-text", ["--duration", "abc"], ["--duration:", "got 'abc'"]),
    ("duration-negative", ["--duration", "-5"], ["--duration: must be > 0", "got '-5'"]),
    ("duration-zero-unit", ["--duration", "0 min"], ["--duration: must be > 0", "got '0 min'"]),
    ("duration-nan", ["--duration", "nan"], ["--duration: must be finite", "got 'nan'"]),
    ("duration-wrong-unit", ["--duration", "5 kg"], ["--duration: needs a unit convertible to s", "got '5 kg'"]),
    ("duration-below-dt", ["--duration", "0.005"], ["--duration:", "dt_out (0.01 s)", "got '0.005'"]),
    ("duration-too-long", ["--duration", "1e9"], ["--duration:", "output points", "got '1e9'"]),
    ("dt-out-zero", ["--dt-out", "0"], ["--dt-out: must be > 0", "got '0'"]),
    ("dt-out-above-duration", ["--duration", "2", "--dt-out", "3"], ["--dt-out:", "duration (2 s)", "got '3'"]),
    ("unknown-flag", ["--speed", "3"], ["--speed"]),
    ("flag-without-value", ["--duration"], ["--duration", "requires an argument"]),
]


@pytest.mark.parametrize("extra, needles", [c[1:] for c in FLAG_CASES], ids=[c[0] for c in FLAG_CASES])
def test_bad_flag_is_refused_in_one_line(tmp_path, capsys, extra, needles):
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(capsys, ["simulate", str(TEMPLATE), "--out", str(out), *extra])
    assert_refused(code, stdout, stderr, *needles)
    assert stdout == ""
    assert not out.exists()


@pytest.mark.parametrize(
    "args, needles",
    [
        (["simulate"], ["Missing argument", "SCENARIO"]),
        (["modes"], ["Missing argument", "SCENARIO"]),
        (["bode", "--out"], ["--out", "requires an argument"]),
        (["frobnicate"], ["frobnicate"]),
    ],
    ids=["simulate-no-scenario", "modes-no-scenario", "bode-out-no-value", "unknown-command"],
)
def test_usage_errors(tmp_path, capsys, monkeypatch, args, needles):
    monkeypatch.chdir(tmp_path)  # a default out/ would land here
    code, stdout, stderr = run_cli(capsys, args)
    assert_refused(code, stdout, stderr, *needles)
    assert list(tmp_path.iterdir()) == []


def test_out_is_an_existing_file(tmp_path, capsys):
    out = tmp_path / "taken"
    out.write_text("keep me")
    code, stdout, stderr = run_cli(capsys, ["simulate", str(TEMPLATE), "--out", str(out), "--duration", "1"])
    assert_refused(code, stdout, stderr, "--out: exists and is not a folder", str(out))
    assert out.read_text() == "keep me"


def test_bad_scenario_through_modes_and_bode(tmp_path, capsys):
    data = template()
    data["drillstring"]["k_c"] = -1.0
    path = tmp_path / "neg.toml"
    path.write_text(toml_dumps(data), encoding="utf-8")
    for args in (["modes", str(path), "--json"], ["bode", str(path), "--out", str(tmp_path / "b")]):
        code, stdout, stderr = run_cli(capsys, args)
        assert_refused(code, stdout, stderr, "neg.toml: drillstring.k_c:", "got -1.0")
        assert stdout == ""
    assert not (tmp_path / "b").exists()
