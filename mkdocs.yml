site_name: twolink_ctl
site_description: >-
  The two-link planar elbow arm under computed-torque control, as block
  diagrams on the Python Control Systems Library: a course in robot control.
docs_dir: docs
strict: true
# Pages are files (tutorial.html, not tutorial/): the site works opened from
# disk, without a server (the offline plugin below sets it too).
use_directory_urls: false

theme:
  name: material
  font: false            # system fonts: the site works offline
  features:
    - navigation.sections
    - navigation.footer
    - content.code.copy
  palette:
    primary: indigo

# Figures and printed numbers are made from the real code on every build
# (docs/build_figures.py, run by this hook); nothing in docs/generated/ is
# committed.
hooks:
  - docs/hooks.py

# Math is LaTeX in the pages and docstrings, typeset into SVG when the site
# is built (docs/typeset.py, run by the hook): no script, no network.
extra_css:
  - stylesheets/extra.css

extra:
  polyfills:
    - javascripts/iframe-worker.js

exclude_docs: |
  *.py
  generated/**/*.txt
  generated/**/*.md
  generated/**/*.dot
  generated/**/*.json

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.tabbed:
      alternate_style: true
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: [docs/generated, "."]
      check_paths: true

plugins:
  - search
  # Opened from disk, search reads its index from a script
  # (search/search_index.js) and runs in a frame instead of a Web Worker
  # (javascripts/iframe-worker.js, below; a file of the site, so the plugin
  # fetches no shim of its own).
  - material/offline
  - mkdocstrings:
      handlers:
        python:
          options:
            extensions:
              - docs/griffe_sphinx_roles.py
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: false
            filters: ["!^_"]
            show_symbol_type_heading: true
            show_symbol_type_toc: true

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Lessons:
      - 1. Computed torque: examples/computed_torque.md
      - 2. Dropping Coriolis: examples/dropping_coriolis.md
      - 3. No feed-forward: examples/no_feedforward.md
      - 4. PID and stability: examples/pid_and_stability.md
      - 5. A law of your own, in a file: examples/my_law.md
      - 6. PD + gravity, no inertia model: examples/pd_without_inertia.md
      - "Beyond: robust computed torque": examples/robust_control.md
      - "Beyond: adaptive computed torque": examples/adaptive_control.md
      - "Beyond: digital control": examples/digital_control.md
  - Linearised analysis: analysis.md
  - Robustness: robustness.md
  - Performance: performance.md
  - From the MATLAB original: matlab.md
  - API reference:
      - api/index.md
      - Laws and blocks: api/laws.md
      - Trajectories: api/trajectories.md
      - The arm's equations: api/dynamics.md
      - Diagram and simulation: api/simulation.md
      - Sweeps: api/sweeps.md
      - Scenarios and model files: api/scenario.md
      - Analysis: api/analysis.md
      - Reports: api/report.md
      - Figures: api/plotting.md
      - Command line: api/cli.md
