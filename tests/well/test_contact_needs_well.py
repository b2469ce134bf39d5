"""Engine "contact" without a [well] table: one check (``stickslip.well.spec.contact_needs_well``), one message
shape, from every door — a scenario file, ``with_overrides``, ``stickslip simulate --engine``, a batch, a sweep,
map or robustness file, and a run set up without its wellbore.

Each refusal is one line naming the key (``simulation.engine`` or ``engine``) and the scenario, exit code 2 from
the command line, no traceback and nothing written.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest

import stickslip
from stickslip.cli import main
from stickslip.errors import StickslipInputError
from stickslip.runs import engines
from stickslip.runs.overrides import setup_run
from stickslip.scenario import load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cases import dumps  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-open-loop.toml"
#: The message of every door: an optional ``<file>: `` in front, the key, the engine, the scenario.
SHAPE = re.compile(r"^(?:[^ ]+: )?(?:simulation\.)?engine: 'contact' needs a scenario with a \[well\] table "
                   r"\(got (?:scenario 'paper-open-loop'|a run set up without a wellbore)\)$")


def _refused(capsys, argv: list[str], out: Path) -> str:
    """Run the CLI; assert exit 2, one stderr line without a traceback, nothing on stdout, ``out`` not written."""
    code = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, captured.err
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    assert captured.out == "" and not out.exists()
    assert lines[0].startswith("error: ")
    return lines[0].removeprefix("error: ")


def test_scenario_file_asking_for_contact_without_a_well(tmp_path, capsys):
    data = tomllib.loads(PAPER.read_text())
    data.setdefault("simulation", {})["engine"] = "contact"
    path = tmp_path / "bad.toml"
    path.write_text(dumps(data))
    line = _refused(capsys, ["simulate", str(path), "--out", str(tmp_path / "out")], tmp_path / "out")
    assert line.startswith("bad.toml: simulation.engine: "), line
    assert SHAPE.match(line), line


def test_command_line_engine_flag(tmp_path, capsys):
    line = _refused(capsys, ["simulate", str(PAPER), "--engine", "contact", "--out", str(tmp_path / "o")],
                    tmp_path / "o")
    assert line.startswith("engine: ") and SHAPE.match(line), line


@pytest.mark.parametrize("kind", ["sweep", "map", "robustness"])
def test_study_files(tmp_path, capsys, kind):
    text = {
        "sweep": f'scenario = "{PAPER}"\nengine = "contact"\n[grid]\nwob_N = [1e5]\n',
        "map": f'scenarios = ["{PAPER}"]\nengine = "contact"\n'
               '[x]\nname = "wob_N"\nrange = { start = "80 kN", stop = "120 kN", num = 2 }\n'
               '[y]\nname = "mu_static"\nrange = { start = 0.6, stop = 0.8, num = 2 }\n',
        "robustness": f'controllers = ["{ROOT / "scenarios" / "paper-closed-loop.toml"}"]\nengine = "contact"\n'
                      'n = 2\nseed = 1\n[uncertain]\nwob_N = { dist = "uniform", low = "80 kN", high = "120 kN" }\n',
    }[kind]
    path = tmp_path / f"{kind}.toml"
    path.write_text(text)
    out = tmp_path / "out"
    line = _refused(capsys, [kind, str(path), "--out", str(out), "--quiet"], out)
    assert line.startswith(f"{kind}.toml: engine: ") or f"{path}: engine: " in line, line
    want = "paper-closed-loop" if kind == "robustness" else "paper-open-loop"
    assert SHAPE.match(line.replace(want, "paper-open-loop")), line


def test_library_doors():
    paper = load_scenario(PAPER)
    doors = {
        "with_overrides": lambda: paper.with_overrides(engine="contact"),
        "simulate": lambda: stickslip.simulate(paper, engine="contact"),
        "simulate_batch": lambda: stickslip.simulate_batch(paper, {"wob_N": [1e5]}, engine="contact"),
        "setup_for": lambda: engines.setup_for(paper, {}, 0, "contact"),
        "run": lambda: engines.run(setup_run(paper, {}), "contact"),
    }
    for name, door in doors.items():
        with pytest.raises(StickslipInputError) as err:
            door()
        text = str(err.value)
        assert "\n" not in text and SHAPE.match(text), (name, text)
        assert text.startswith("engine: "), (name, text)
    assert "without a wellbore" in str(pytest.raises(StickslipInputError, doors["run"]).value)
