# The docs site: `make docs` builds it into site/ (`.venv/bin/mkdocs serve` to preview); `make test` builds it
# with --strict, so a broken link, a missing page or a docstring the API reference cannot read fails.
# Offline by design: no web fonts, no social cards, no analytics.
site_name: soppi_gym
site_description: Sampling-based MPC (MPPI, SOPPI, Stein MPC, SVG-MPPI) as Stable-Baselines3-style agents
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  /hooks.py
hooks:
  - docs/hooks.py   # serves results/ and ARCHITECTURE.md at their repository paths (see the file)
watch:
  - soppi_gym
  - results
  - ARCHITECTURE.md

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

validation:
  omitted_files: info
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
  - pymdownx.highlight
  - pymdownx.inlinehilite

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
              # the docstrings group parameters ("nx, nu: ..."), which Google style cannot name
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Agents: agents.md
  - Planners:
      - The four planners: planners.md
      - SOPPI, as implemented: soppi.md
      - Stein MPC and SVG-MPPI: baselines.md
  - Your own model and cost: own-model.md
  - MuJoCo envs: mujoco.md
  - Tasks:
      - Cart-pole swing-up: tasks/cartpole.md
      - Walker2d: tasks/walker.md
      - Pushing: tasks/pushing.md
      - Point mass and obstacle: tasks/point_mass_obstacle.md
  - Experiments app: experiments.md
  - SB3 baselines: sb3.md
  - Videos: videos.md
  - Tuning: tuning.md
  - Speed: speed.md
  - Security: security.md
  - Tests: tests.md
  - Measured results:
      - Overview: measured.md
      - Does SOPPI beat MPPI?: results/soppi_verdict/README.md
      - SB3 beside the planners: results/sb3_vs_planners/README.md
      - Table I (cart-pole): results/paper_cartpole/README.md
      - Particle efficiency: results/particle_efficiency/README.md
      - Update rules: results/update_rules/README.md
      - Where could SOPPI help?: results/soppi_investigation/README.md
      - Cart-pole foundation: results/cartpole_foundation/README.md
      - Baselines in autograd mode: results/baselines/README.md
      - Benchmarks: results/benchmarks/README.md
      - InvertedPendulum-v5: results/mujoco_pendulum/README.md
      - Walker2d (Table III): results/paper_walker/README.md
      - Walker2d, 10-s episodes: results/walker_10s/README.md
      - Point mass and obstacle: results/point_mass_obstacle/README.md
      - Pushing (Table II): results/paper_push/README.md
      - Experiments app plugins: results/experiments_app/README.md
      - Generated reports:
          - Does SOPPI beat MPPI? (tables): results/soppi_verdict/tables.md
          - SB3 beside the planners: results/sb3_vs_planners/report.md
          - Table I: results/paper_cartpole/report.md
          - Particle efficiency: results/particle_efficiency/report.md
          - Update rules: results/update_rules/report.md
          - Where could SOPPI help?: results/soppi_investigation/report.md
          - Cart-pole foundation: results/cartpole_foundation/report.md
          - InvertedPendulum-v5: results/mujoco_pendulum/report.md
          - Walker2d, flat ground: results/paper_walker/report.md
          - Walker2d, stairs: results/paper_walker/stairs/report.md
          - Pushing: results/paper_push/report.md
  - Architecture: ARCHITECTURE.md
  - API reference:
      - Agents: api/agents.md
      - Core: api/core.md
      - Envs: api/envs.md
      - Costs: api/costs.md
      - Models: api/models.md
      - Experiments: api/experiments.md
  - Research notes:
      - Baselines' reference code: notes/baselines_research.md
      - MuJoCo: notes/mujoco_research.md
      - Walker reference gait: notes/walker_reference_gait.md
