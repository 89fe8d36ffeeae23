"""Scenario files: every shipped one loads; a bad file is rejected naming the file, the key and the reason."""

from __future__ import annotations

import tomllib

import pytest

from bench.cli import main
from bench.runner import scenario


@pytest.mark.parametrize("name", scenario.shipped())
def test_every_shipped_scenario_loads_with_the_values_of_its_file(name):
    """The loaded scenario carries what its file says, read here independently with tomllib; keys the file
    leaves out get the documented defaults (lockstep, seed 0, the controller from whether it has a gait)."""
    loaded = scenario.load(name)
    raw = tomllib.loads((scenario.SCENARIO_DIR / f"{name}.toml").read_text())
    assert loaded.source.name == f"{name}.toml"
    assert (loaded.name, loaded.duration_s, loaded.seed, loaded.clock) == (
        raw["name"],
        raw["duration"],
        raw.get("seed", 0),
        raw.get("clock", "lockstep"),
    )
    assert (loaded.host, loaded.gait, loaded.plant, loaded.passing) == tuple(
        raw.get(key, {}) for key in ("host", "gait", "plant", "pass")
    )
    assert loaded.controller == raw.get("host", {}).get("controller", "impedance" if "gait" in raw else "hold")
    pushes = [(p.body, p.start_s, p.duration_s, list(p.force)) for p in loaded.pushes]
    assert pushes == [(p.get("body", "torso"), p["start"], p["duration"], p["force"]) for p in raw.get("push", [])]
    assert [(f.kind, f.start_s) for f in loaded.faults] == [(f["kind"], f["start"]) for f in raw.get("fault", [])]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            'name = "x"\nduration = 1.0\n[gait]\nspeed = 7.0\n',
            "bad.toml: gait.speed: 7.0 is greater than the maximum of 2.0",
        ),
        (
            'name = "x"\nduration = 1.0\nspeeed = 1\n',
            "bad.toml: (top level): Additional properties are not allowed ('speeed'",
        ),
        ('name = "x"\n', "bad.toml: (top level): 'duration' is a required property"),
        ('name = "x"\nduration = "long"\n', "bad.toml: duration: 'long' is not of type 'number'"),
        (
            'name = "x"\nduration = 1\n[host]\ncontroller = "magic"\n',
            "bad.toml: host.controller: 'magic' is not one of",
        ),
        ('name = "x"\nduration = 1\n[[push]]\nstart = 1\nduration = 0.1\nforce = [1, 2]\n', "bad.toml: push.0.force"),
        ("name = = broken", "bad.toml: not valid TOML"),
        (
            'name = "x"\nduration = 1\n[plant]\nperturb = { share = 0.7 }\n',
            "bad.toml: plant.perturb.share: 0.7 is greater than the maximum of 0.5",
        ),
        (
            'name = "x"\nduration = 1\n[host]\ncontroller = "computed-torque"\n[gait]\nstep_adjustment = true\n',
            'bad.toml: gait.step_adjustment: true needs host.controller = "impedance"',
        ),
        (
            'name = "x"\nduration = 1\n[host]\ncontroller = "computed-torque"\n[gait]\nmultibody_zmp = true\n',
            'bad.toml: gait.multibody_zmp: true needs host.controller = "impedance"',
        ),
        (
            'name = "x"\nduration = 1\n[gait]\nmultibody_zmp = true\nstep_adjustment = true\n',
            "bad.toml: gait.multibody_zmp needs a fixed footstep plan",
        ),
    ],
)
def test_bad_scenarios_name_the_file_the_key_and_the_reason(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(scenario.ScenarioError) as info:
        scenario.load(str(path))
    assert message in str(info.value)


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(scenario.ScenarioError, match=r"not one of .*stand"):
        scenario.load("no-such-scenario")


def test_the_run_command_rejects_a_bad_scenario_with_exit_2_and_one_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nduration = -1\n')
    assert main(["run", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml: duration: -1 is less than the minimum of 0.01" in err[0]
