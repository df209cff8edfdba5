site_name: thrust-oed
site_description: In-space thrust estimation for low-thrust propulsion from GPS fixes
docs_dir: docs
strict: true
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/generated.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
            show_signature_annotations: true
            separate_signature: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - How-to guides:
      - Your receiver's file: how-to/receiver-files.md
      - Find what the model misses: how-to/diagnose.md
      - Calibrate the error bar on your orbit: how-to/calibrate.md
      - Design on the full model: how-to/design-full-model.md
      - A trade study: how-to/trade-study.md
      - A Monte Carlo on a cluster: how-to/monte-carlo.md
      - Update after each downlink: how-to/in-flight.md
  - Reference:
      - Commands: reference/commands.md
      - Scenario keys: reference/scenario.md
      - File formats: reference/file-formats.md
      - Exit statuses: reference/exit-status.md
      - Methods and verdicts: reference/methods.md
      - Python API: reference/python-api.md
  - Validation:
      - Overview: validation/index.md
      - The seeds reproduced: validation/seeds.md
      - Independent truths: validation/truths.md
      - Against peers: validation/peers.md
      - Monte Carlo calibration: validation/monte-carlo.md
      - The diagnosis: validation/diagnose.md
      - In flight: validation/in-flight.md
