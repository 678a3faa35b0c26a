site_name: geql
site_description: Reinforcement learning with boosted trees (GEQL, IAUU), baselines, benchmarks and a voxel world
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Get started:
      - Install: get-started/install.md
      - Quick start: get-started/quickstart.md
      - Coming from Stable-Baselines3: get-started/from-sb3.md
      - Examples: get-started/examples.md
  - Guide:
      - Choosing a preset: guide/presets.md
      - Hyperparameter reference: guide/hyperparameters.md
      - Python API: guide/python-api.md
      - Command line: guide/cli.md
      - Environments:
          - guide/environments.md
          - Blackjack: guide/environments/blackjack.md
          - n-Chain: guide/environments/nchain.md
          - Visual Grid World: guide/environments/visual-grid.md
          - Visual Hill Climbing: guide/environments/hill-climbing.md
          - MinAtar: guide/environments/minatar.md
          - Any Gymnasium env: guide/environments/gymnasium.md
      - Experiments and specs: experiments.md
      - Tuning hyperparameters: guide/tuning.md
      - The voxel world: voxel.md
      - Reproducibility and provenance: guide/reproducibility.md
      - Security and trust model: security.md
      - Writing your own component, env or spec: guide/extending.md
  - Algorithms:
      - GEQL: algorithms/geql.md
      - IAUU: algorithms/iauu.md
      - Baselines: algorithms/baselines.md
  - Benchmarks:
      - benchmarks/index.md
      - geql against Stable-Baselines3: benchmarks/sb3.md
      - GEQL against deep RL: benchmarks/deep-rl.md
      - Sparse rewards: benchmarks/sparse.md
      - Performance: benchmarks/performance.md
  - Reproduction:
      - The paper's figures: reproduction.md
      - Committed reports: results/README.md
  - Design notes:
      - design-notes/index.md
      - Why these defaults: design-notes/defaults.md
      - Long runs and the fall with backups: design-notes/long-runs.md
      - How far ahead the values see: design-notes/horizon.md
      - Blackjack: design-notes/blackjack.md
      - Exploration: design-notes/exploration.md
      - Layout: design-notes/layout.md
      - Boolean features read sparse: design-notes/sparse-trees.md
  - API reference:
      - geql: api/geql.md
      - geql.errors: api/geql.errors.md
      - geql.config: api/geql.config.md
      - geql.reference: api/geql.reference.md
      - geql.envs: api/geql.envs.md
      - geql.experiments: api/geql.experiments.md
      - geql.tuning: api/geql.tuning.md
  - Changelog: changelog.md

# The experiment reports under results/ are reached from the reproduction pages, not the nav.
not_in_nav: |
  results/*/report.md
  results/tune/*/report.md

exclude_docs: |
  images/*.py
  hooks/*.py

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
  - pymdownx.highlight
  - pymdownx.superfences

hooks:
  - docs/hooks/sphinx_roles.py

plugins:
  - search
  - include-markdown
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
