"""The persistent compilation cache turned on by `import antherjax`, and its opt-out."""

import os
import subprocess
import sys


def _cache_dir(env):
    code = "import antherjax, jax; print(jax.config.jax_compilation_cache_dir)"
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, **env},
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_import_enables_the_cache_in_the_given_directory(tmp_path):
    assert _cache_dir({"ANTHERJAX_CACHE": str(tmp_path / "c")}) == str(tmp_path / "c")
    assert (tmp_path / "c").is_dir()


def test_opt_out(tmp_path):
    assert _cache_dir({"ANTHERJAX_CACHE": "off"}) == "None"


def test_unwritable_directory_leaves_the_cache_off(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert _cache_dir({"ANTHERJAX_CACHE": str(blocker / "sub")}) == "None"
