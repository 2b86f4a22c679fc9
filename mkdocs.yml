site_name: cdem toolkit
site_description: Post-processing, structure measurement and a numba engine for 2-D discrete element models of tectonic structures
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - search.highlight
    - content.code.copy
  palette:
    primary: blue grey
nav:
  - Home: index.md
  - Usage: usage.md
  - Tutorials:
      - Read a cdem2D run: tutorials/01-read-a-cdem2d-run.ipynb
      - Calibrate a material: tutorials/02-calibrate-a-material.ipynb
      - Watch a running model: tutorials/03-watch-a-running-model.ipynb
      - Measure the structures: tutorials/04-measure-the-structures.ipynb
      - How robust is my fault?: tutorials/05-how-robust-is-my-fault.ipynb
      - Synthetic seismic: tutorials/06-synthetic-seismic.ipynb
  - Measuring structures: STRUCTURE.md
  - Ensembles over seeds: ENSEMBLES.md
  - Synthetic seismic: SEISMIC.md
  - The run folder: FORMAT.md
  - Validation: VALIDATION.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - Development: development.md
  - API reference:
      - Runs and increments: api/run.md
      - Analyses: api/analysis.md
      - Structures: api/structure.md
      - Ensembles: api/ensembles.md
      - Seismic: api/seismic.md
      - Rendering and exports: api/render.md
      - Jupyter: api/notebook.md
      - The engine: api/engine.md
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocs-jupyter:
      include: ["tutorials/*.ipynb"]
      execute: !ENV [CDEM_DOCS_EXECUTE, false]
      include_source: true
      allow_errors: false
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_if_no_docstring: false
            heading_level: 2
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
