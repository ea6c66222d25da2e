site_name: taskctl
site_description: QP-based task-priority control of robot arms
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Examples: examples.md
  - API:
      - Robot models: api/robots.md
      - Task protocol and stack: api/core.md
      - Tasks: api/tasks.md
      - Sinks (MuJoCo, callback): api/sinks.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
