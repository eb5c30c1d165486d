site_name: jaxtether
site_description: Differentiable deployment dynamics of tethered two-body systems (Modi & Misra 1979)
docs_dir: docs
theme:
  name: material
markdown_extensions:
  - pymdownx.arithmatex:
      generic: true
  - admonition
  - tables
extra_javascript:
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
nav:
  - Home: index.md
  - Physics: physics.md
  - Reproducing the paper: reproduction.md
  - Closed-form degenerate case: analytic.md
  - Aerodynamic drag: drag.md
  - Lumped-mass cross-check: validation.md
  - Deployment-law design: optimisation.md
  - Monte Carlo: montecarlo.md
  - Mission files: missions.md
  - Integrators: integrators.md
  - Benchmarks: benchmarks.md
  - API: api.md
