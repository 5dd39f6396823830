"""Generate the site pages that do not live in docs/ (run by mkdocs-gen-files during `make docs`).

- `index.md`: README.md, with its links into docs/ made relative to the site root.
- `reference/...`: one API page per module of src/antherjax, found by walking the package tree,
  so a module that is added or renamed is documented (and becomes a target of the docstrings'
  `[`antherjax.x.y`][]` cross-references) without editing this file. The top-level page
  documents `antherjax.__all__` under the public names, grouped as in `__init__.py`.
- `SUMMARY.md`: the navigation (mkdocs-literate-nav): home, docs/*.md, notebooks, reference.
"""

from __future__ import annotations

import ast
import json
import pathlib
import re

import mkdocs_gen_files

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = "antherjax"
#: Layer order of the subpackages in the navigation; any other subpackage follows, sorted.
LAYERS = ["errors", "model", "solvers", "analysis", "fit", "plots", "cli"]


def title_of_markdown(text: str, default: str) -> str:
    match = re.search(r"^# (.+)$", text, re.MULTILINE)
    return match.group(1).strip() if match else default


# Home page: the README, its `docs/...` links rewritten (docs/ is the site root).
readme = (ROOT / "README.md").read_text(encoding="utf-8")
with mkdocs_gen_files.open("index.md", "w") as f:
    f.write(re.sub(r"\]\(docs/", "](", readme))

# Hand-written pages: every docs/*.md, in file-name order.
pages = [(title_of_markdown(p.read_text(encoding="utf-8"), p.stem), p.name)
         for p in sorted((ROOT / "docs").glob("*.md"))]

# Notebooks: docs/hooks.py registers them in place; here, only their titles for the nav.
notebooks = []
for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
    nb = json.loads(path.read_text(encoding="utf-8"))
    heading = next((title_of_markdown("".join(c["source"]), "") for c in nb["cells"]
                    if c["cell_type"] == "markdown"), "")
    notebooks.append((heading or path.stem, f"notebooks/{path.name}"))


# API reference: one page per module.
def layer_key(parts: tuple[str, ...]) -> tuple:
    if len(parts) == 1:
        return (-1,)
    head = parts[1]
    rank = LAYERS.index(head) if head in LAYERS else len(LAYERS)
    return (rank, head, *parts[2:])


def exported_groups(init: pathlib.Path) -> list[tuple[str, list[str]]]:
    """`__all__` of the package, split at its `# group` comments."""
    source = init.read_text(encoding="utf-8")
    node = next(n for n in ast.parse(source).body if isinstance(n, ast.Assign)
                and any(getattr(t, "id", None) == "__all__" for t in n.targets))
    lines = source.splitlines()[node.lineno - 1:node.end_lineno]
    groups: list[tuple[str, list[str]]] = [("", [])]
    for line in lines:
        comment = re.match(r"\s*#\s*(.+)$", line)
        if comment:
            groups.append((comment.group(1).strip(), []))
        else:
            groups[-1][1].extend(re.findall(r"[\"'](\w+)[\"']", line))
    return [(g, names) for g, names in groups if names]


reference = mkdocs_gen_files.Nav()
modules = []
for path in (SRC / PACKAGE).rglob("*.py"):
    rel = path.relative_to(SRC).with_suffix("")
    parts = rel.parts
    if parts[-1] == "__main__" or (parts[-1].startswith("_") and parts[-1] != "__init__"):
        continue
    if parts[-1] == "__init__":
        parts = parts[:-1]
        doc = pathlib.Path(*parts, "index.md")
    else:
        doc = rel.with_suffix(".md")
    modules.append((parts, doc, path))

for parts, doc, path in sorted(modules, key=lambda m: layer_key(m[0])):
    ident = ".".join(parts)
    with mkdocs_gen_files.open(pathlib.Path("reference", doc), "w") as f:
        if parts == (PACKAGE,):
            # The public API, grouped by layer as in `__all__`: documented here under its
            # public names (`antherjax.AntherParams.to_vector` is a link target only if it
            # is rendered under that name), and again on the page of its defining module.
            f.write(f"::: {ident}\n    options:\n      members: false\n\n")
            for group, names in exported_groups(path):
                if group:
                    f.write(f"## {group.capitalize()}\n\n")
                f.writelines(f"::: {PACKAGE}.{n}\n    options:\n      heading_level: 3\n\n"
                             for n in names)
        else:
            f.write(f"::: {ident}\n")
    reference[parts] = doc.as_posix()

# Navigation.
with mkdocs_gen_files.open("SUMMARY.md", "w") as nav:
    nav.write("* [Home](index.md)\n")
    nav.writelines(f"* [{title}]({name})\n" for title, name in pages)
    nav.write("* Notebooks\n")
    nav.writelines(f"    * [{title}]({uri})\n" for title, uri in notebooks)
    nav.write("* API reference\n")
    for item in reference.items():
        nav.write("    " * (item.level + 1) + f"* [{item.title}](reference/{item.filename})\n")
