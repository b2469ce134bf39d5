"""`stickslip app` without a browser: the missing extra, bad arguments, the form's TOML round trip."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from stickslip.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_missing_extra_is_one_line_and_exit_2(monkeypatch, capsys):
    import stickslip.app as app

    monkeypatch.setattr(app, "missing_dependency", lambda: "dash")
    assert main(["app", "--no-browser"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'stickslip[app]'" in err[0] and err[0].startswith("error: ")


def test_bad_scenario_and_port_refused_before_serving(tmp_path, capsys):
    pytest.importorskip("dash")
    bad = tmp_path / "bad.toml"
    text = (ROOT / "scenarios" / "paper-closed-loop.toml").read_text().replace('J_b = "471.97 kg*m^2"',
                                                                                 'J_b = "-471.97 kg*m^2"')
    bad.write_text(text)
    assert main(["app", str(bad), "--no-browser"]) == 2
    assert "drillstring.J_b" in capsys.readouterr().err
    assert main(["app", "--port", "0", "--no-browser"]) == 2
    assert "--port" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["paper-closed-loop", "paper-open-loop", "pi-stiff", "paper-smc", "field-3200m"])
def test_form_round_trip_gives_the_same_scenario(name):
    """A scenario put into the form and read back validates to the same parameters (SI)."""
    pytest.importorskip("tomli_w")
    from stickslip.app import scenario_form as sf
    from stickslip.scenario import scenario_from_dict

    data = tomllib.loads((ROOT / "scenarios" / f"{name}.toml").read_text())
    back = sf.apply_fields(data, sf.fields_from_dict(data))
    a = scenario_from_dict(copy.deepcopy(data), source="a").to_dict()
    b = scenario_from_dict(back, source="a").to_dict()
    assert a == b
    assert back["simulation"]["engine"] == "fast"


@pytest.mark.parametrize(("message", "field"), [
    ("x.toml: bit_rock.wob: must be > 0, got [-5000.0]", "wob"),
    ("x.toml: bit_rock.mu_s: Input should be greater than 0", "bit_rock"),
    ("x.toml: drillstring.J_b: Input should be greater than 0", "drillstring"),
    ("x.toml: controller.reference: needs a unit", "reference"),
    ("x.toml: controller.gains.K_R: bad", "drive"),
    ("x.toml: simulation.duration: must be > 0", "duration"),
    ("something else entirely", "general"),
])
def test_message_marks_its_field(message, field):
    from stickslip.app.scenario_form import field_of

    assert field_of(message) == field


def test_bare_numbers_take_the_display_unit():
    pytest.importorskip("tomli_w")
    from stickslip.app import scenario_form as sf

    data = tomllib.loads((ROOT / "scenarios" / "paper-closed-loop.toml").read_text())
    f = sf.fields_from_dict(data)
    from dataclasses import replace

    si = sf.apply_fields(data, replace(f, wob="100", wob_step_t="", wob_step_to="", reference="10"), "si")
    field = sf.apply_fields(data, replace(f, wob="22", wob_step_t="", wob_step_to="", reference="100"), "field")
    assert si["bit_rock"]["wob"] == "100 kN" and si["controller"]["reference"] == "10 rad/s"
    assert field["bit_rock"]["wob"] == "22 klbf" and field["controller"]["reference"] == "100 rpm"
    with pytest.raises(sf.FieldError) as err:
        sf.apply_fields(data, replace(f, drive="[controller"))
    assert err.value.field == "drive"


def test_a_string_in_a_well_runs_on_the_contact_engine():
    """The form keeps the [well] table and the app runs (and writes) the contact engine, as `simulate` does.

    The check: the app's run equals ``stickslip.simulate(..., engine="contact")`` column by column and differs
    from the bit-friction-only fast engine (the wellbore friction of Well A takes most of the surface torque).
    """
    pytest.importorskip("tomli_w")
    import numpy as np

    import stickslip
    from stickslip.app import runs, scenario_form as sf
    from stickslip.scenario import scenario_from_dict

    data = tomllib.loads((ROOT / "scenarios" / "well-a-offbottom.toml").read_text())
    data.setdefault("simulation", {})["duration"] = "3 s"
    back = sf.apply_fields(data, sf.fields_from_dict(data))
    assert back["simulation"]["engine"] == "contact" and back["well"] == data["well"]
    # the set-point staircase (a 51-step schedule table) survives the one-line form field
    assert isinstance(data["controller"]["reference"], dict)
    assert back["controller"]["reference"] == data["controller"]["reference"]
    scenario = scenario_from_dict(back, source="a")
    assert runs.app_engine(scenario) == "contact"
    run = runs.simulate(scenario)
    direct = stickslip.simulate(scenario_from_dict(copy.deepcopy(back), source="a"), engine="contact")
    assert run.result.meta["engine"] == "contact"
    np.testing.assert_array_equal(run.result.torque_top, direct.torque_top)
    fast = stickslip.simulate(scenario_from_dict(copy.deepcopy(back), source="a"), engine="fast")
    assert np.max(np.abs(fast.torque_top - direct.torque_top)) > 1e3  # N·m: the wellbore's torque is missing
