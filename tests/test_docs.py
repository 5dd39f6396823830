"""The documentation site builds in strict mode: a cross-reference in a docstring (`[`antherjax.X`][]`)
that resolves to nothing, a broken link or a missing page fails the build.

To keep the test short, the notebooks are rendered *without* executing them
(`ANTHERJAX_DOCS_EXECUTE=false`, read by mkdocs.yml): tests/test_notebooks.py already executes
every notebook, and `make docs` executes them as part of the real build.
"""

import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "antherjax"


def test_docs_build_strict(tmp_path):
    site = tmp_path / "site"
    env = {**os.environ, "ANTHERJAX_DOCS_EXECUTE": "false",
           "DISABLE_MKDOCS_2_WARNING": "true", "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
         str(ROOT / "mkdocs.yml"), "--site-dir", str(site)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )
    problems = [line for line in proc.stderr.splitlines() if line.startswith(("WARNING", "ERROR"))]
    assert proc.returncode == 0, "\n".join(problems) or proc.stderr[-4000:]

    assert (site / "index.html").is_file()  # the README
    for page in (ROOT / "docs").glob("*.md"):
        assert (site / page.stem / "index.html").is_file(), page.name
    for nb in (ROOT / "notebooks").glob("*.ipynb"):
        assert (site / "notebooks" / nb.stem / "index.html").is_file(), nb.name
    # One API page per module of the package, whatever the modules are called today.
    for module in PACKAGE.rglob("*.py"):
        rel = module.relative_to(PACKAGE.parent).with_suffix("")
        if rel.name.startswith("_") and rel.name != "__init__":
            continue
        page = rel.parent if rel.name == "__init__" else rel
        assert (site / "reference" / page / "index.html").is_file(), module
    # Docstring cross-references became links.
    api = (site / "reference" / "antherjax" / "index.html").read_text(encoding="utf-8")
    assert 'id="antherjax.AntherParams"' in api and "autorefs-internal" in api
