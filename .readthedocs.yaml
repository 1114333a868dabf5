# Read the Docs: the same build as `make docs` (Sphinx, MyST Markdown, warnings as errors)
version: 2
build:
  os: ubuntu-24.04
  tools:
    python: "3.11"
sphinx:
  configuration: docs/conf.py
  fail_on_warning: true
python:
  install:
    - method: pip
      path: .
      extra_requirements: [docs, sweep, atari, maze, minari, zoo]
