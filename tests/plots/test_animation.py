"""The path animation: frame order follows the physics (hysteresis), files are written right."""

import json

import pytest

import antherjax as aj
from antherjax.plots.animation import animate, path_frames
from antherjax.cli import main


@pytest.fixture(scope="module")
def lily_tr(lily):
    return aj.transitions(lily)


@pytest.fixture(scope="module")
def frames(lily, lily_tr):
    return path_frames(lily, frames=8, transitions=lily_tr, n_points=41, hold=2)


def _runs(seq, path):
    cases = [f.case for f in seq if f.path == path]
    return [c for i, c in enumerate(cases) if i == 0 or cases[i - 1] != c]


def test_dehydration_curls_snaps_and_opens(frames):
    assert _runs(frames, "dehydration") == ["I", "II", "III"]
    lams = [f.lambda_plus for f in frames if f.path == "dehydration"]
    assert lams == sorted(lams, reverse=True)


def test_rehydration_closes_and_jumps_back_at_the_fold(frames, lily_tr):
    assert _runs(frames, "rehydration") == ["III", "II", "I"]
    # Hysteresis: on rehydration case II persists past the snap-through, up to the fold.
    last_ii = max(f.lambda_plus for f in frames if f.path == "rehydration" and f.case == "II")
    first_i = min(f.lambda_plus for f in frames if f.path == "rehydration" and f.case == "I")
    assert float(lily_tr.snap_through) < last_ii < float(lily_tr.fold) < first_i
    assert first_i - float(lily_tr.fold) < 1e-5  # the transition itself is a frame


def test_jumps_are_captioned_at_the_transitions(frames, lily_tr):
    caps = {(f.path, f.caption): f.lambda_plus for f in frames if f.caption}
    assert caps[("dehydration", "snap-through: I → II")] == pytest.approx(
        float(lily_tr.snap_through), abs=1e-5)
    assert caps[("dehydration", "the anther opens: II → III")] == pytest.approx(
        float(lily_tr.opening), abs=1e-5)
    assert caps[("rehydration", "fold: jumps back to I")] == pytest.approx(
        float(lily_tr.fold), abs=1e-5)


def test_gif_is_written_with_its_frames(tmp_path, lily, lily_tr):
    from PIL import Image

    out = tmp_path / "path.gif"
    info = animate(str(out), lily, path="dehydration", frames=4, transitions=lily_tr, dpi=30)
    assert out.stat().st_size > 1000
    with Image.open(out) as im:
        # Pillow merges identical consecutive frames (the held jumps) into longer ones.
        assert 4 <= im.n_frames <= info["frames"]
    assert [e["caption"] for e in info["events"]] == [
        "snap-through: I → II", "the anther opens: II → III"]


def test_bad_output_names_give_one_line_errors(tmp_path, capsys):
    code = main(["animate", "--out", str(tmp_path / "film.avi")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "must end in .gif or .mp4" in err and "\n" not in err
    code = main(["animate", "--out", str(tmp_path / "f.gif"), "--range", "2", "1"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "lambda range" in err and "\n" not in err


def test_cli_json(tmp_path, capsys):
    out = tmp_path / "cli.gif"
    code = main(["animate", "--out", str(out), "--frames", "3", "--path", "rehydration", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and out.exists()
    assert [e["caption"] for e in data["events"]] == [
        "the walls close: III → II", "fold: jumps back to I"]


def test_mp4_needs_ffmpeg(tmp_path, lily, lily_tr):
    from matplotlib import animation

    out = tmp_path / "path.mp4"
    if animation.writers.is_available("ffmpeg"):
        animate(str(out), lily, path="dehydration", frames=3, transitions=lily_tr, dpi=30)
        assert out.stat().st_size > 1000
    else:
        with pytest.raises(aj.InputError, match="needs ffmpeg"):
            animate(str(out), lily, transitions=lily_tr)
