# The documentation site: `mkdocs build --strict` (CI) or `mkdocs serve` (local preview).
# mkdocs-material + mkdocstrings: see docs/about-docs.md for why.
site_name: pantors
site_description: Railway pantograph - overhead contact line interaction with active control
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks.py
  pypi.md
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
hooks:
  - docs/hooks.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: google
            docstring_options:
              # Some docstrings document two parameters in one entry ("a, b: ...").
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 3
            merge_init_into_class: true
            show_if_no_docstring: false
markdown_extensions:
  - admonition
  - tables
  - attr_list
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The physics and its references: physics.md
  - User guide:
      - The paper's study: guide/paper-study.md
      - Catenary and EN 50318: guide/en50318.md
      - Controllers: guide/controllers.md
      - Identification from a shaker test: guide/identification.md
      - Studies and sweeps: guide/studies.md
  - Examples: examples.md
  - Reference:
      - Python API: api.md
      - Command line: cli.md
  - Validation: validation.md
  - Notes:
      - EN 50318 inputs and sources: en50318.md
      - Studies, in detail: studies.md
      - Body vibration input: body_vibration.md
      - Installation irregularities: irregularities.md
      - Resource limits: resource-limits.md
      - Transfer functions against the paper: transfer_functions.md
      - Identification, in detail: identification.md
      - Linearized mode: linearized.md
      - Modal model (experimental): modal.md
      - Performance: performance.md
      - Comparison with Exudyn: exudyn_comparison.md
  - About these docs: about-docs.md
