site_name: broadbench
site_description: BROAD benchmark for robust inertial orientation estimation
repo_url: https://github.com/dlaidig/broad
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Conventions: conventions.md
  - The dataset: dataset.md
  - Metrics and evaluation: metrics.md
  - Algorithms: algorithms.md
  - Your own filter, fast: own-filter.md
  - Benchmark: benchmark.md
  - Robustness: robustness.md
  - Reports: reports.md
  - Build your own benchmark: prep.md
  - Command line: cli.md
  - Python API: api.md
  - Development: development.md
hooks:
  - docs/hooks/generate.py
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            members_order: source
            filters: ["!^_"]
            show_submodules: false
            heading_level: 3
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
