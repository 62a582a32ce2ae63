site_name: sqfit
site_description: People and articulated objects as trees of superquadrics, fitted to one RGB image
docs_dir: docs
nav:
  - Home: index.md
  - Representation: representation.md
  - Mesh conversion: conversion.md
  - Rendering: rendering.md
  - Synthetic benchmark: dataset.md
  - Data format: data-format.md
  - Fitting: fitting.md
  - Command line: command-line.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Dependencies: dependencies.md
