site_name: zonoreach
site_description: >-
  Provably safe LLM-driven robots: data-driven zonotope reachability, LP collision checks
  with certificates, and plan adjustment.
docs_dir: docs
strict: true

theme:
  name: material
  # No web fonts: the site builds and reads offline.
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      primary: indigo
      toggle:
        icon: material/brightness-4
        name: Light mode

nav:
  - Home: index.md
  - Concepts:
      - Sets and the emptiness LP: concepts/sets.md
      - The data-driven tube: concepts/reachability.md
      - The filter's guarantee: concepts/guarantee.md
  - Tutorial: tutorial.md
  - Quickstart notebook: notebooks/quickstart.md
  - Results: results.md
  - LLM servers: llm.md
  - API reference:
      - Overview: api/index.md
      - zonoreach.sets: api/sets.md
      - zonoreach.datadriven: api/datadriven.md
      - zonoreach.experimental: api/experimental.md
      - zonoreach.adjust: api/adjust.md
      - zonoreach.llm: api/llm.md
      - zonoreach.sim: api/sim.md
  - Changelog: changelog.md
  - Contributing: contributing.md

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      # Generated files (benchmarks/results/*.md, committed) and the top-level
      # CHANGELOG.md and CONTRIBUTING.md are included from the repository root. A missing
      # file fails the build instead of leaving a hole in the page.
      base_path:
        - !relative $config_dir
      check_paths: true

# The maths is rendered to MathML at build time (docs/scripts/math_hook.py): no page loads
# a script or a stylesheet from the network.
hooks:
  - docs/scripts/math_hook.py
  # Runs docs/notebooks/*.ipynb and publishes them with their outputs and plots.
  - docs/scripts/notebook_hook.py

extra_css:
  - stylesheets/extra.css

exclude_docs: |
  scripts/
  templates/

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      # docs/templates/python/material/module.html.jinja: the `members_only` extra.
      custom_templates: docs/templates
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            # Each layer page renders its package `__init__`: exactly the names in its
            # `__all__` (classes and functions, then constants: docs/api/*.md), in that
            # order, so new exports appear without editing the docs.
            filters: public
            members_order: [__all__, source]
            show_submodules: false
            show_root_heading: false
            show_root_toc_entry: false
            heading_level: 2
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            # Undocumented objects are hidden (dataclass fields are documented in their
            # class docstring); tests/test_docs.py requires a docstring for every name in
            # every `__all__`, so no export can silently disappear from the pages.
            show_if_no_docstring: false
            show_source: false
