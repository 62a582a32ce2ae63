site_name: sqfit
site_description: People and articulated objects as trees of superquadrics, fitted to one RGB image
docs_dir: docs
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Fit your own photos: photos.md
  - Representation: representation.md
  - Fitting: fitting.md
  - Regressor: regressor.md
  - Posterior: posterior.md
  - "Notebook: uncertainty analysis": notebooks/uncertainty_analysis.ipynb
  - "Notebook: calibration": notebooks/calibration.ipynb
  - Command line: command-line.md
  - Data format: data-format.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - API reference: api.md
  - Development log: development/log.md
  - Past results: development/past-results.md
  - Fit timings, change by change: development/fit-timings.md
plugins:
  - search
  # the notebooks are committed without outputs and executed when the site is
  # built; SQFIT_DOCS_EXECUTE=false builds without running them (the tests run them with nbclient)
  - mkdocs-jupyter:
      execute: !ENV [SQFIT_DOCS_EXECUTE, true]
      include: ["notebooks/*.ipynb"]
      allow_errors: false
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
