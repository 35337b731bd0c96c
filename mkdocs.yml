# The documentation site: `pip install -e '.[docs]' && mkdocs build --strict`
# (tests/test_docs.py builds it with warnings as errors; `mkdocs serve` to browse).
site_name: cso-codegen
site_description: Model-free Cartesian control-observer (Arteaga et al., Automatica 2006), derived, generated, verified
docs_dir: docs
site_dir: site
strict: true
theme:
  name: readthedocs
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Guide:
      - The scheme and its equations: EQUATIONS.md
      - The paper's experiment: EXPERIMENT.md
      - Your own arm: OWN_ARM.md
      - Descriptions, field by field: DESCRIPTIONS.md
      - The first guess of the gains: FIRST_GUESS.md
      - Tuning: TUNING.md
      - The firmware: FIRMWARE.md
      - Commands and options: COMMANDS.md
  - Design:
      - How the toolkit is built: DESIGN.md
      - The pipeline, stage by stage: PIPELINE.md
      - Plant parameters and provenance: PARAMETERS.md
  - Measurements:
      - Benchmarks: BENCHMARKS.md
      - Growth with the number of joints: GROWTH.md
  - API reference:
      - The public API: api/index.md
      - Loading the artifacts: api/load.md
      - Experiments: api/experiment.md
      - The loop: api/loop.md
      - Studies: api/studies.md
      - Derivation: api/derive.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code
