site_name: ckik-qp
site_description: >-
  Constrained inverse-kinematics strategies (CRMRC, dimension reduction,
  hierarchical QP, SNS, WLN) on constant-curvature continuum manipulators
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false            # no web fonts: the site works offline
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

hooks:
  - docs/_ext/hooks.py

exclude_docs: |
  /_ext/

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            preload_modules: [ckik_qp, solvers, experiments]
            docstring_style: google
            extensions:
              - docs/_ext/sphinx_roles.py:SphinxRoles
            filters: ["!^_"]
            members_order: source
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_submodules: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 2

nav:
  - Home: index.md
  - Guide:
      - Architecture: architecture.md
      - Strategies (SNS, WLN): strategies.md
      - The hierarchical QP: hqp.md
      - Sweeps: sweeps.md
      - Results: results.md
      - Tracking: tracking.md
      - One control step at a time: control.md
      - Figures: figures.md
      - Interactive views: view.md
      - Reliability: reliability.md
  - API reference:
      - api/index.md
      - ckik_qp: api/ckik_qp.md
      - Model: api/model.md
      - IK loop:
          - Strategy contract: api/ik/strategy.md
          - solve and solve_batch: api/ik/loop.md
          - Engine and rules: api/ik/engine.md
          - Tracking: api/ik/tracking.md
          - Control step: api/ik/control.md
      - QP layer: api/qp.md
      - Linear algebra: api/linalg.md
      - Compiled code: api/compiled.md
      - Exceptions: api/exceptions.md
      - Validation: api/validation.md
      - Extras: api/extras.md
      - Strategies:
          - api/solvers/index.md
          - crmrc: api/solvers/crmrc.md
          - drm: api/solvers/drm.md
          - hqp: api/solvers/hqp.md
          - sns: api/solvers/sns.md
          - wln: api/solvers/wln.md
          - radial: api/solvers/radial.md
      - Experiments:
          - Case files: api/experiments/runner.md
          - Configuration: api/experiments/config.md
          - Sweeps and the store: api/experiments/sweeps.md
          - Reports: api/experiments/reports.md
          - Interactive views: api/experiments/view.md
