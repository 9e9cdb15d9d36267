site_name: ctrl-bench
site_description: Control-Tutored Reinforcement Learning experiments
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - toc.follow
    - content.code.copy
nav:
  - Home: index.md
  - Configuration and the command line: configuration.md
  - Extending ctrl-bench: extending.md
  - Studies: studies.md
  - Results layout: results.md
  - Interrupted runs and resume: resume.md
  - Hyperparameter search: tuning.md
  - Performance: performance.md
  - Deviations and choices: deviations.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
