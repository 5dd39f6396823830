import json
import os
import subprocess
import sys

import pytest

from antherjax.cli import main


def _run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_equilibrium_json_has_the_documented_keys(capsys):
    code, out, _ = _run(["equilibrium", "--lambda-plus", "1.6", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert set(data) == {
        "case", "lambda_plus", "moment_base", "contact_force", "contact_s", "y_symmetry",
        "stable", "shape",
    }
    assert data["case"] == "II" and data["contact_s"] == 1.0 and data["stable"] is True
    assert data["contact_force"] == pytest.approx(1.6877, abs=1e-4)
    assert data["moment_base"] == pytest.approx(-1.4087, abs=1e-4)
    assert set(data["shape"]) == {"s", "x", "y", "theta"}
    assert abs(data["shape"]["x"][-1]) < 1e-9


def test_equilibrium_flags_override_the_preset(capsys):
    code, out, _ = _run(
        ["equilibrium", "--lambda-plus", "1.2", "--preset", "mutant", "--phi", "5", "--beta", "0.2",
         "--json"], capsys,
    )
    # Overriding the mutant's β and Φ back to wild-type values gives the wild type.
    assert code == 0 and json.loads(out)["case"] == "III"
    code, out, _ = _run(["equilibrium", "--lambda-plus", "1.3", "--preset", "mutant", "--json"], capsys)
    assert json.loads(out)["case"] == "II" and json.loads(out)["contact_s"] == 1.0


def test_case_iii_json_has_null_contact(capsys):
    code, out, _ = _run(["equilibrium", "--lambda-plus", "1.0", "--json"], capsys)
    data = json.loads(out)
    assert data["case"] == "III" and data["contact_s"] is None and data["contact_force"] == 0.0


def test_readable_summary(capsys):
    code, out, _ = _run(["equilibrium", "--lambda-plus", "1.8", "--path", "rehydration"], capsys)
    assert code == 0 and "case          II" in out and "contact force" in out


def test_transitions_json(capsys):
    code, out, _ = _run(["transitions", "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and {"opening", "snap_through", "fold"} <= set(data)
    assert data["opening"] == pytest.approx(1.4003, abs=5e-5)


@pytest.mark.parametrize(
    "args, words",
    [
        (["equilibrium", "--lambda-plus", "nan"], "lambda_plus must be finite and > 0"),
        (["equilibrium", "--lambda-plus", "-1"], "lambda_plus must be finite and > 0"),
        (["equilibrium", "--lambda-plus", "1.6", "--alpha", "-5"], "alpha must be > 0"),
        (["equilibrium", "--lambda-plus", "1.6", "--x0", "2"], "0 < x0 < 1"),
        (["transitions", "--theta0", "0"], "0 < theta0 <= pi"),
    ],
)
def test_bad_input_is_one_line_and_nonzero(capsys, args, words):
    code, out, err = _run(args, capsys)
    assert code != 0 and out == ""
    assert words in err and err.count("\n") == 1 and "Traceback" not in err


def test_ctrl_c_is_one_line_and_exit_130(capsys, monkeypatch):
    from antherjax.cli import commands

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "_cmd_transitions", interrupted)
    assert main(["transitions"]) == 130
    out, err = capsys.readouterr()
    assert err == "antherjax: interrupted\n" and out == ""


def test_console_script_runs_as_a_process(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "antherjax")
    env = dict(os.environ, ANTHERJAX_CACHE=str(tmp_path / "cache"))
    bad = subprocess.run([exe, "equilibrium", "--lambda-plus", "0"], capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and bad.stderr.startswith("antherjax: error: lambda_plus")
    assert "Traceback" not in bad.stderr


# ---------------------------------------------------------------- sweep and sensitivity
SWEEP = ["sweep", "--quantity", "opening", "--vary", "phi=2:10,beta=0.1:0.4", "--samples", "24",
         "--chunk", "8", "--no-progress"]


@pytest.mark.parametrize(
    "args, words",
    [
        (["sweep", "--quantity", "opening", "--vary", "psi=1:2", "--samples", "8"],
         "unknown parameter 'psi' in --vary"),
        (["sweep", "--quantity", "opening", "--vary", "phi=10:2", "--samples", "8"],
         "range of phi must have LO < HI, got 10:2"),
        (["sweep", "--quantity", "opening", "--vary", "phi=2:2", "--samples", "8"], "LO < HI"),
        (["sweep", "--quantity", "opening", "--vary", "beta=-0.1:0.4", "--samples", "8"],
         "range of beta -0.1:0.4: beta must be > 0, got -0.1"),
        (["sweep", "--quantity", "opening", "--vary", "beta=0:0.4", "--samples", "8"],
         "beta must be > 0"),
        (["sweep", "--quantity", "opening", "--vary", "phi=2:10", "--samples", "0"],
         "samples must be a positive integer, got 0"),
        (["sweep", "--quantity", "opening", "--vary", "phi=2:10", "--samples", "-5"],
         "samples must be a positive integer"),
        (["sweep", "--quantity", "opening", "--vary", "phi=2:10", "--samples", "8",
          "--lambda-plus", "1.6"], "hydration itself"),
        (["sweep", "--quantity", "equilibrium", "--vary", "phi=2:10", "--samples", "8"],
         "needs --lambda-plus"),
        (["sweep", "--quantity", "opening", "--vary", "phi=2:10,beta=0.1:0.4", "--samples", "3",
          "--design", "grid"], "a grid over 2 parameters needs samples >= 4, got 3"),
        (["sweep", "--quantity", "opening", "--vary", "phi=2:10", "--samples", "8",
          "--processes", "0"], "--processes must be >= 1"),
        (["sweep", "--quantity", "opening", "--vary", "phi=2:10", "--samples", "8",
          "--coordinator", "nowhere"], "--coordinator must be HOST:PORT"),
        (["sweep", "--quantity", "opening", "--vary", "phi=2:10", "--samples", "8",
          "--coordinator", "10.0.0.1:1234", "--num-processes", "2"], "needs --num-processes P"),
        (["sensitivity", "--quantity", "fold", "--vary", "theta0=2:4", "--samples", "8"],
         "0 < theta0 <= pi, got 4"),
        (["sensitivity", "--quantity", "fold", "--vary", "kappa=0:1", "--samples", "8"],
         "unknown parameter 'kappa'"),
        (["sensitivity", "--quantity", "fold", "--vary", "phi=3:1", "--samples", "8"],
         "LO < HI"),
        (["sensitivity", "--quantity", "fold", "--vary", "beta=-1:0.2", "--samples", "8"],
         "beta must be > 0"),
        (["sensitivity", "--quantity", "fold", "--vary", "phi=2:10", "--samples", "0"],
         "samples must be a positive integer"),
        (["sensitivity", "--quantity", "contact_force", "--vary", "phi=2:10", "--samples", "8"],
         "needs --lambda-plus"),
    ],
)
def test_bad_study_input_is_one_line_before_any_work(capsys, tmp_path, args, words):
    out = ["--out", str(tmp_path / "s.csv")] if args[0] == "sweep" else []
    code, stdout, err = _run(args + out, capsys)
    assert code == 2 and stdout == ""
    assert words in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "s.csv").exists()


def test_sweep_writes_rows_and_resumes(capsys, tmp_path):
    full, cut = tmp_path / "full.csv", tmp_path / "cut.csv"
    code, stdout, _ = _run(SWEEP + ["--out", str(full), "--json"], capsys)
    assert code == 0
    summary = json.loads(stdout)
    assert summary["rows"] == 24 and summary["computed"] == 24 and summary["failed"] == 0
    lines = full.read_text().splitlines(keepends=True)
    assert lines[0] == "phi,beta,opening,ok,error\n" and len(lines) == 25
    cut.write_text("".join(lines[:11]) + lines[11][:7])  # interrupted inside row 11
    code, stdout, _ = _run(SWEEP + ["--out", str(cut)], capsys)
    assert code == 0 and "24 rows in" in stdout and "14 computed" in stdout
    assert cut.read_text() == full.read_text()
    code, _, err = _run(["sweep", "--quantity", "opening", "--vary", "phi=2:10,beta=0.1:0.4",
                         "--samples", "24", "--seed", "5", "--out", str(cut)], capsys)
    assert code == 2 and "is not row 1 of this design" in err and err.count("\n") == 1
    code, _, err = _run(["sweep", "--quantity", "transitions", "--vary", "phi=2:10,beta=0.1:0.4",
                         "--samples", "24", "--out", str(cut)], capsys)
    assert code == 2 and "has columns phi,beta,opening,ok,error" in err


@pytest.mark.slow
def test_two_local_processes_give_the_single_process_rows(capsys, tmp_path):
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    assert _run(SWEEP + ["--out", str(one)], capsys)[0] == 0
    code, stdout, err = _run(SWEEP + ["--out", str(two), "--processes", "2"], capsys)
    assert code == 0, err
    assert two.read_text() == one.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.csv", "two.csv"]


def test_sensitivity_json_and_plot(capsys, tmp_path):
    png = tmp_path / "s.png"
    code, stdout, _ = _run(["sensitivity", "--quantity", "opening", "--vary",
                            "phi=2:10,theta0=1.9:2.4", "--samples", "16", "--json", "--plot",
                            str(png)], capsys)
    assert code == 0 and png.stat().st_size > 0
    data = json.loads(stdout)
    assert set(data["indices"]) == {"phi", "theta0"}
    assert {"S1", "S1_conf", "ST", "ST_conf", "dgsm"} <= set(data["indices"]["phi"])
    assert any("10 % larger Φ" in line for line in data["summary"])


def test_every_flag_of_every_command_says_what_it_is():
    # Issue 13, item 7: every flag has help text, with its unit where it has one; the model
    # parameters' flags are shared by most commands and say theirs (theta0 in radians).
    import argparse

    from antherjax.cli.commands import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    silent = []
    for name, sub in commands.choices.items():
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if not (action.help and action.help.strip()):
                silent.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
    assert not silent, f"flags without help: {', '.join(silent)}"
    theta0 = next(a for a in commands.choices["posterior"]._actions
                  if "--theta0" in a.option_strings)
    assert "radians" in theta0.help


@pytest.mark.parametrize("args", [["posterior", "x.csv", "--L0", "2000", "--seed", "x"],
                                  ["equilibrium"], ["fit", "x.csv", "--loss", "l2"], [],
                                  ["fit", "x.csv", "--bogus", "1"], ["nosuch"]])
def test_a_malformed_command_line_is_one_line(capsys, args):
    with pytest.raises(SystemExit) as stop:
        main(args)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("\n") == 1 and "error:" in err and "--help" in err
    if args:  # the command's own help, where there is one
        assert f"antherjax {args[0]} --help" in err or (args == ["nosuch"] and
                                                        "(see antherjax --help)" in err)
