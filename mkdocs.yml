site_name: singval
site_description: Controlling singular values with semidefinite programming (Kovalsky et al., SIGGRAPH 2014) on CVXPY
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks/reference_pages.py
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 2
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            merge_init_into_class: true
            show_if_no_docstring: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Applications:
      - Deformation: apps/deformation.md
      - Extremal quasiconformal maps: apps/quasiconformal.md
      - Volumetric parameterisation: apps/parameterization.md
      - Non-rigid ICP: apps/nonrigid-icp.md
      - Rotations: apps/rotations.md
  - Guides:
      - Comparing solvers: guides/solvers.md
      - Editor support (JSON Schema): guides/schema.md
  - Reference:
      - Python API: reference/api.md
      - YAML run configs: reference/yaml.md
      - Command line: reference/cli.md
  - Background:
      - Architecture: architecture.md
      - The paper's setups: paper-setups.md
      - CVXPY PSD canonicaliser: cvxpy-psd-canonicaliser.md
