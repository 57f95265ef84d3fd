site_name: tdfalcon
site_description: >-
  FALCON and TD-FALCON: fusion ART networks that learn by reinforcement and take IF-THEN rules
  as prior knowledge (Rust library, command-line tool, Python package).
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo

# The data folders under docs/ hold experiment outputs (curves, configurations, per-cell
# reports); scripts and tests read them there. The site renders the reports it links to (not in
# the navigation) and leaves out the rest (the knowledge cells' reports name plots that are not
# stored).
exclude_docs: |
  requirements.txt
  /ablation/results.jsonl
  /reproduction/**/curves.csv
  /knowledge/results/**/curves.csv
  /knowledge/results/**/report.md
  /rules/x-av/curves.csv
  /gymnasium/runs.jsonl

not_in_nav: |
  /reproduction/**/report.md
  /rules/x-av/report.md
  /gymnasium/table.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          # Read statically (griffe), from the sources and the stubs of the native module:
          # the site needs no Rust build.
          paths: [crates/tdfalcon-py/python]
          options:
            allow_inspection: false
            docstring_style: auto
            # The Python modules' docstrings may document several parameters in one entry
            # ("names, bounds, values: ..."), which griffe would take for one unknown name.
            docstring_options:
              default: numpy
              per_style_options:
                google:
                  warn_unknown_params: false
                  warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            merge_init_into_class: true
            show_if_no_docstring: false
            heading_level: 2
            filters: ["!^_"]

nav:
  - Home: index.md
  - Getting started:
      - getting-started/install.md
      - getting-started/paper-experiment.md
      - getting-started/first-agent.md
  - Tutorials:
      - tutorials/minefield-rules.md
      - tutorials/gymnasium-task.md
      - tutorials/ray-sweep.md
  - How-to guides:
      - how-to/rule-files.md
      - how-to/presets.md
      - how-to/save-load-replay.md
      - how-to/extract-rules.md
      - how-to/benchmark.md
  - Reference:
      - reference/cli.md
      - reference/configuration.md
      - reference/rule-language.md
      - reference/agent-file.md
      - reference/python-api.md
      - reference/rust-api.md
  - Concepts:
      - concepts/index.md
      - concepts/fusion-art.md
      - concepts/td-falcon.md
      - concepts/rules.md
      - concepts/knowledge.md
      - concepts/minefield.md
  - Results:
      - results/reproduction.md
      - results/knowledge.md
      - results/imperfect-knowledge.md
      - results/per-action.md
      - results/rule-extraction.md
      - results/gymnasium.md
      - results/gymnasium-baselines.md
      - results/gymnasium-settings.md
      - results/gymnasium-speed.md
      - results/ablation.md
      - results/speed.md
      - results/limitations.md
  - Project:
      - changelog.md
      - contributing.md
