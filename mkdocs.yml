# The documentation site: `pip install '.[docs]' && mkdocs build --strict` (or `mkdocs serve`).
site_name: btlang
site_description: Behavior trees that drive a plant, with guarantees
docs_dir: docs
site_dir: site
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Specs: specs.md
  - Semantics: semantics.md
  - Checks: checks.md
  - Command line: cli.md
  - Editors: editors.md
  - Python API: api.md
  - API reference: reference.md
  - Networks: networks.md
  - Learning: learning.md
  - The pendulum: pendulum.md
  - Interop: interop.md
  - BT.CPP nodes: btcpp_nodes.md
  - Choices: choices.md
  - Architecture: architecture.md
  - Benchmarks:
      - benchmarks/README.md
      - benchmarks/check.md
      - benchmarks/sampled.md
      - benchmarks/arch_comp.md
      - benchmarks/training.md
      - benchmarks/pendulum.md
      - benchmarks/limits.md
      - benchmarks/campaign.md
      - benchmarks/backends.md
      - benchmarks/mlp.md
      - benchmarks/lsp.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: sphinx
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
