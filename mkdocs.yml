# The documentation site: python -m mkdocs serve (or build --strict; tests/test_docs.py does).
site_name: tmpc
site_description: Task and motion policy compiler - specs of a robot among uncontrollable agents to verified standalone controllers
docs_dir: docs
exclude_docs: |
  /hooks.py
hooks:
  - docs/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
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
  - Overview: index.md
  - Language reference: language.md
  - Diagnostics: diagnostics.md
  - Why unrealizable (tmpc explain): explain.md
  - Limits and refusals: limits.md
  - Architecture: architecture.md
  - Stages:
      - Placement graph: motion.md
      - Agents' bodies: bodies.md
      - Games and synthesis: synthesis.md
      - Exact engine: exact.md
      - CEGIS engine: cegis.md
      - Symbolic engine: symbolic.md
      - Several goals, recurrence, fairness: gr1.md
  - Using controllers:
      - The emitted controller: controller.md
      - Editors: editors.md
  - Sweeps: sweep.md
  - Benchmark: benchmark.md
