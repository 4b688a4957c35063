# The roboctl documentation: `mkdocs build --strict` (warnings are errors; CI runs it).
# Every example and figure is produced by docs/hooks/roboctl_docs.py during the build.
site_name: roboctl
site_description: Manipulator control, from PID to learned policies, on Pinocchio and MuJoCo.
docs_dir: docs
site_dir: site
# Plain .html links: pages work from any static file server (and their links from disk).
use_directory_urls: false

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

exclude_docs: |
  hooks/
  examples/

hooks:
  - docs/hooks/roboctl_docs.py

theme:
  name: material
  # No web fonts: the site must render offline, with nothing fetched from the network.
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            filters: ["!^_"]
            heading_level: 2

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - attr_list
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Choosing a control law: choosing.md
  - Control laws:
      - PID: laws/pid.md
      - PD + gravity: laws/pd-gravity.md
      - Computed torque: laws/computed-torque.md
      - Sliding mode: laws/sliding-mode.md
      - Adaptive (Slotine–Li): laws/adaptive.md
      - H∞: laws/hinf.md
      - Iterative learning control: laws/ilc.md
      - Joint impedance: laws/joint-impedance.md
      - Cartesian impedance: laws/cartesian-impedance.md
      - Impedance (full model): laws/impedance.md
      - Admittance: laws/admittance.md
      - Hybrid force/position: laws/hybrid.md
      - Operational space + null space: laws/osc.md
      - Model predictive control: laws/mpc.md
      - Learned policies: laws/learned.md
  - Concepts:
      - Architecture: concepts/architecture.md
      - A control tick: concepts/control-tick.md
      - Models and plants: concepts/models-and-plants.md
      - Your own robot: concepts/robot-files.md
      - Videos and logs: concepts/video-and-logs.md
      - Model error and sensor realism: concepts/model-error.md
      - Rates and the real-time loop: concepts/real-time.md
      - Safety: concepts/safety.md
      - Sweeps: concepts/sweeps.md
      - Tuning: tuning.md
  - API reference:
      - Overview: api/index.md
      - Core types, errors, CLI: api/core.md
      - Models: api/models.md
      - Plants: api/plants.md
      - Trajectories: api/trajectories.md
      - Controllers: api/controllers.md
      - Estimators: api/estimators.md
      - Runtime: api/runtime.md
      - Experiments: api/experiments.md
      - Log formats: api/logs.md
      - Rendering: api/rendering.md
      - Learning: api/learning.md
      - Batched simulation: api/batch.md
  - Changelog: changelog.md
