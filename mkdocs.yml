site_name: twolink_ctl
site_description: >-
  The two-link planar elbow arm under computed-torque control, as block
  diagrams on the Python Control Systems Library: a course in robot control.
docs_dir: docs
strict: true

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

exclude_docs: |
  *.py
  generated/**/*.txt
  generated/**/*.md
  generated/**/*.dot

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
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

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Lessons:
      - 1. Computed torque: examples/computed_torque.md
      - 2. Dropping Coriolis: examples/dropping_coriolis.md
      - 3. No feed-forward: examples/no_feedforward.md
      - 4. PID and stability: examples/pid_and_stability.md
      - 5. Your own block diagram: examples/block_diagram.md
  - Linearised analysis: analysis.md
  - From the MATLAB seed: matlab.md
  - API reference: api.md
