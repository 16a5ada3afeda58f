# The documentation site: `pip install -e ".[docs]" && mkdocs build --strict` (or `mkdocs serve`).
# docs/gen_pages.py generates the pages that document the code (the options, the plants
# matrix, the equation index, the cases' measured claims) when the site is built.
site_name: replearn
site_description: Repetitive (iterative) learning control of serial robot manipulators from any URDF
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - toc.follow
    - search.highlight
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo
      toggle:
        icon: material/weather-night
        name: dark mode
    - scheme: slate
      primary: indigo
      toggle:
        icon: material/weather-sunny
        name: light mode

# the generator, the case runner and the stored figures are not pages.
exclude_docs: |
  *.py
  cases/*.json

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
  - pymdownx.highlight
  - pymdownx.details

plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_pages.py
  - mkdocs-jupyter:
      include: ["notebooks/*.ipynb"]
      execute: !ENV [REPLEARN_DOCS_EXECUTE, false]
      allow_errors: false
      include_source: true
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide:
      - Runs and their options: guide/runs.md
      - The laws and the thesis: guide/laws.md
      - Every law's options: guide/options.md
      - Plants and adapters: guide/plants.md
      - The trial model and the check: guide/convergence.md
      - "Your robot: motion, memory, logs": guide/your-robot.md
      - Sweeps on Dask: guide/sweeps.md
      - "Speed: the compiled trial": guide/speed.md
      - The viewer: guide/viewer.md
      - Adding a law: guide/adding-a-law.md
  - Thesis cases:
      - The case list: cases.md
      - "ch2: the survey laws": cases/ch2.md
      - "ch4: two operational modes": cases/ch4.md
      - "ch5: motion and force on a constraint": cases/ch5.md
      - "ch6: flexible joints": cases/ch6.md
      - "ch8: neural learning of motion": cases/ch8.md
      - "ch9: neural learning of force": cases/ch9.md
      - "ch10: neural learning of flexible joints": cases/ch10.md
  - Equation index: equations.md
  - Notebooks:
      - notebooks/index.md
      - Your own URDF in five minutes: notebooks/your_own_urdf.ipynb
      - "Chapter 4: two operational modes": notebooks/ch4_two_modes.ipynb
      - "Chapter 5: motion and force on a constraint": notebooks/ch5_constrained.ipynb
      - "Chapter 6: flexible joints": notebooks/ch6_flexible.ipynb
      - "Chapter 8: neural learning of motion": notebooks/ch8_neural_motion.ipynb
      - "Chapter 9: neural learning of force": notebooks/ch9_neural_force.ipynb
      - "Chapter 10: neural learning of flexible joints": notebooks/ch10_neural_flexible.ipynb
  - API reference:
      - reference/index.md
      - Runs: reference/runs.md
      - Controller: reference/controller.md
      - Plant: reference/plant.md
      - Robot: reference/robot.md
      - Trial and Trajectory: reference/trial.md
      - check: reference/check.md
  - Readings and choices: readings.md
  - The package in layers: architecture.md
