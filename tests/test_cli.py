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


def test_console_script_runs_as_a_process(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "antherjax")
    env = dict(os.environ, ANTHERJAX_CACHE=str(tmp_path / "cache"))
    bad = subprocess.run([exe, "equilibrium", "--lambda-plus", "0"], capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and bad.stderr.startswith("antherjax: error: lambda_plus")
    assert "Traceback" not in bad.stderr
