# pre-commit install  ->  ruff (lint with fixes, then format) and mypy on every commit, with the
# versions of requirements/lint.txt (make lint installs them in .venv-lint; run `make lint` once).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv-lint/bin/ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: .venv-lint/bin/ruff format
        language: system
        types: [python]
      - id: mypy
        name: mypy (src/)
        entry: .venv-lint/bin/mypy --python-executable .venv/bin/python
        language: system
        pass_filenames: false
        files: ^src/
