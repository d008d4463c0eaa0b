# The rigc docs site: `pip install -e '.[docs]' && mkdocs build --strict` (CI: .ci/run).
# Offline by design: no web fonts, no CDN scripts (theme.font: false).
site_name: rigc
site_description: A data-driven character-rig compiler
docs_dir: docs
exclude_docs: |
  _pending/
  _hooks/
strict: true
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/_hooks/spec_reference.py
plugins:
  - search
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - mkdocs-click
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started:
      - Install: getting-started/install.md
      - Your first rig in five minutes: getting-started/first-rig.md
      - "Tutorial: the wrist twist": getting-started/wrist-twist.md
  - Guides:
      - Skinning and weights: guides/skinning.md
      - Expressions and driven keys: guides/expressions.md
      - Constraints and twist: guides/constraints.md
      - IK: guides/ik.md
      - Muscles, shapes and correctives: guides/shapes.md
      - Flesh: guides/flesh.md
      - Dynamic curves: guides/dynamic-curves.md
      - Components and mirroring: guides/components.md
      - Interchange: guides/interchange.md
      - Farm bakes: guides/farm.md
      - The viewer: guides/viewer.md
      - Golden tests in CI: guides/golden.md
      - Editor schema: guides/editor.md
  - Reference:
      - The spec: reference/spec.md
      - The CLI: reference/cli.md
      - Outputs and exit codes: reference/outputs.md
      - Conventions: reference/conventions.md
      - The shipped rigs: reference/shipped-rigs.md
  - Internals:
      - Architecture: internals/architecture.md
      - Adding a node kind: internals/node-kinds.md
      - Benchmarks: internals/benchmarks.md
      - Benchmark history: internals/benchmarks-history.md
      - CI, pins and dependencies: internals/ci.md
