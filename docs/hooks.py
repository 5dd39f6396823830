"""MkDocs hooks: the notebooks in place, and no page for the generated navigation file.

`on_files` puts the repository's notebooks/*.ipynb into the site where they are.
They are registered in place (not copied into docs/), so that mkdocs-jupyter executes each
with notebooks/ as its working directory, exactly as tests/test_notebooks.py does (they read
`../data` and `../benchmarks`). The priority runs this before the plugins, so mkdocs-jupyter
sees the files and docs/gen_ref_pages.py can list them in the navigation.

`on_nav` drops SUMMARY.md (written by docs/gen_ref_pages.py, read by mkdocs-literate-nav)
from the pages to build: it is the navigation, not a page.
"""

import pathlib

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, InclusionLevel

ROOT = pathlib.Path(__file__).resolve().parents[1]


@event_priority(100)
def on_files(files, config):
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        files.append(File(f"notebooks/{path.name}", src_dir=str(ROOT), dest_dir=config.site_dir,
                          use_directory_urls=config.use_directory_urls))
    return files


def on_nav(nav, config, files):
    summary = files.get_file_from_path("SUMMARY.md")
    if summary is not None:
        summary.inclusion = InclusionLevel.EXCLUDED
    return nav
