# The documentation site: `make docs` builds it into site/ (strict: a warning, such as a
# cross-reference that does not resolve, fails the build). Every page but docs/*.md is
# generated at build time by docs/gen_ref_pages.py: the home page from README.md, the
# notebooks (executed, unless ANTHERJAX_DOCS_EXECUTE=false), one API page per module of
# src/antherjax, and the navigation.
site_name: antherjax
site_description: A fast, differentiable JAX solver for the biomechanics of anther opening.
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  gen_ref_pages.py
  hooks.py
hooks:
  - docs/hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy

markdown_extensions:
  - admonition
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  # docs/hooks.py adds the notebooks before any plugin runs; gen-files writes the other pages
  # and SUMMARY.md, which literate-nav reads last; mkdocs-jupyter renders the notebooks.
  - gen-files:
      scripts:
        - docs/gen_ref_pages.py
  - literate-nav:
      nav_file: SUMMARY.md
  - mkdocs-jupyter:
      include: ["notebooks/*.ipynb"]
      execute: !ENV [ANTHERJAX_DOCS_EXECUTE, true]
      kernel_name: python3     # as tests/test_notebooks.py
      allow_errors: false      # a cell that raises fails the build
      cache: false             # the cache keys on the notebook alone, not on the package code
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null          # the docstrings are Markdown (**Arguments:** lists)
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_if_no_docstring: true
            show_signature_annotations: true
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            heading_level: 1
