"""`antherjax anther`: the JSON table equals the front, pictures are written, errors are one
line with exit status 2 (in-process calls of `antherjax.cli.main`)."""

import json

import pytest

import antherjax as aj
from antherjax.cli import main


@pytest.fixture(scope="module")
def profile_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("profile") / "lily5.csv"
    aj.AntherProfile.lily(5).to_csv(path)
    return path


def test_json_table_and_png(profile_file, tmp_path, capsys):
    out = tmp_path / "anther.png"
    assert main(["anther", "--profile", str(profile_file), "--out", str(out), "--json",
                 "--lambda-plus", "1.6", "--dpi", "30"]) == 0
    data = json.loads(capsys.readouterr().out)
    front = aj.anther_front(aj.read_profile(profile_file))
    assert data["stations"] == front.to_dict()["stations"]
    assert list(data["stations"][0]) == ["z_mm", "L0_um", "x0_um", "opening", "snap_through",
                                         "fold", "release"]
    assert data["first_open"] == pytest.approx(float(front.opening.max()))
    assert out.stat().st_size > 2000


@pytest.mark.parametrize("argv, message", [
    (["--profile", "{bad}"], "profile: x0_um must be < L0_um"),
    (["--preset", "arabidopsis"], "no default Arabidopsis anther profile"),
    (["--out", "{tmp}/a.jpg"], "--out must end in .png or .gif"),
])
def test_errors_are_one_line_and_exit_2(argv, message, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("z_mm,L0_um,x0_um\n0,1000,400\n1,1000,1200\n")
    argv = [a.format(bad=bad, tmp=tmp_path) for a in argv]
    assert main(["anther", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("antherjax: error: ") and message in err and "\n" not in err
