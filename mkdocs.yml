site_name: pushplan
site_description: Plan robot pushes that carry a 3D object to a goal pose, with MuJoCo as the model.
repo_name: pushplan
docs_dir: docs
# Data folders of earlier measurements stay beside the pages they belong to; only pages and pictures are built.
exclude_docs: |
  hooks.py
  *.jsonl
  *.json
  *.log
  *.pdf
  *.toml
  /*/**/*.md
hooks:
  - docs/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            merge_init_into_class: true
            filters: ["!^_"]
validation:
  links:
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Using pushplan:
      - Problem files: problems.md
      - Objects and meshes: objects.md
      - Obstacles: obstacles.md
      - Robots: robots.md
      - Looking at a plan: viewer.md
      - plan.json: plan-json.md
      - "Errors, Ctrl-C, plots and other conveniences": first-hour.md
  - Real tables:
      - Executing on a real table: real-table.md
      - "Push-T: gym-pusht as the table": pusht.md
      - "PyBullet: a second engine as the table": pybullet.md
  - Planners:
      - How the planners work: planners.md
  - Benchmarks:
      - Benchmarks: benchmarks.md
      - "Speed: planning to the end": speed.md
      - Results: results.md
  - Reference:
      - Python API: api.md
      - Command line: cli.md
