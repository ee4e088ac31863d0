site_name: airship_gym
site_description: Gymnasium environments and control analysis for robotic airships (the AS800, Azinheira et al. 2002 model)
repo_name: airship_gym
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - toc.follow

hooks:
  - docs/hooks/env_pages.py

exclude_docs: |
  hooks/
  results/**/*.md
  studies/*/trials/
  studies/*/**/run/
  studies/data/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/hooks/griffe_roles.py:SphinxRoles
            docstring_style: numpy
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_if_no_docstring: false
            show_signature_annotations: false
            separate_signature: true
            signature_crossrefs: false


nav:
  - Home: index.md
  - Environments:
      - envs/index.md
      - StationKeeping-v0: envs/StationKeeping-v0.md
      - StationKeeping-v1: envs/StationKeeping-v1.md
  - Guides:
      - The environment: environment.md
      - The model: model.md
      - Wind and turbulence: wind.md
      - Analysis: analysis.md
      - Sweeps: sweeps.md
      - Trim feasibility: feasibility.md
      - Closed-loop check: closed-loop.md
      - Model-predictive control: mpc.md
      - Imitation of the MPC: imitation.md
      - Agents: agents.md
      - Package layout: layout.md
      - Development and tests: testing.md
  - Benchmark: benchmark.md
  - Studies:
      - studies/index.md
      - "Nominal PPO configuration": studies/ppo-configuration.md
      - Robust configuration: studies/robust-configuration.md
      - Robust chain in less time: studies/robust-training-speed.md
      - Robust observations: studies/robust-observations.md
      - Light-wind bin: studies/robust-light-wind.md
      - LQI measured: studies/lqi-design.md
      - Mutation testing: studies/mutation-testing.md
      - The README before the front door: studies/readme-before-the-front-door.md
      - "Sweep report: smoothness": studies/smoothness/report.md
      - "Sweep report: fast8": studies/fast8/report.md
      - "Sweep report: robust": studies/robust/report_suites.md
      - Pole report: poles-report.md
  - API:
      - api/index.md
      - Parameters: api/parameters.md
      - Dynamics: api/dynamics.md
      - Simulation: api/simulation.md
      - Analysis: api/analysis.md
      - Environments: api/envs.md
      - Utilities: api/util.md
      - Agents: api/agents.md
  - Changelog: changelog.md
