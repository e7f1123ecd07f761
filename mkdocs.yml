# The documentation site: `pip install '.[docs]' && mkdocs serve` (or `mkdocs build --strict`, as CI does).
# MkDocs + Material because the docs are already Markdown (README, docs/*.md: nothing to convert), the docstrings
# are Markdown-friendly (``code``, |Phi|, fenced examples) where Sphinx would read them as reStructuredText, and
# one `--strict` flag turns every broken link and docstring problem into an error.
site_name: jamrheo
site_description: Simulation and analysis of sheared frictionless granular matter near the jamming transition
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - search.highlight

# The home page is the README itself, made into index.md by the hook, with its links rewritten for the site; each
# study's README (studies/NAME/README.md) becomes the page studies/NAME.md the same way.
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
  results/**/workspace/
watch:  # for mkdocs serve (not studies/: their stores change while campaigns run)
  - README.md
  - src/jamrheo

nav:
  - Home: index.md
  - Tutorial: tutorial.ipynb
  - Conventions: conventions.md
  - Campaigns: campaigns.md
  - Scaling analysis: analysis.md
  - Reproducing the paper: reproduce.md
  - Results:
      - "The quick reproduction": results/quick/README.md
      - "Checks of the quick reproduction": results/quick-checks/README.md
      - "Overdamped 3D: Hatano's β claim": results/overdamped-3d/README.md
      - "Overdamped 2D: Olsson and Teitel's system": results/ot2d/README.md
      - "Overdamped 3D: the time step near φ_J": results/overdamped-3d-checks/step-ladder/README.md
      - "Checks of the overdamped Hertz preset": results/overdamped-3d-hertz-checks/README.md
      - "Finite size: N = 500 to 8000": results/finite-size/README.md
      - "Pilot study: linear model, N = 1000": studies/pilot-linear.md
  - API reference: api.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  # docstrings write powers the Python way (d**alpha, zeta**2): asterisks inside a word are not emphasis
  - pymdownx.betterem:
      smart_enable: all

plugins:
  - search
  - mkdocs-jupyter:
      execute: false  # the notebook is stored executed; CI runs it in tests/test_tutorial.py
      include_source: true
      include: ["*.ipynb"]  # not the analysis scripts beside some results
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            members_order: source
            show_root_heading: true
            show_root_toc_entry: false
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
