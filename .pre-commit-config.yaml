# pre-commit install: ruff's lint and format checks and mypy before every commit, with the
# project's own ruff and mypy (make test / make lint install them into .venv), so the hooks need
# no download.  mypy checks the whole of derive/ (pyproject.toml [tool.mypy] files) whichever
# files changed: a change in one module can break the types of another.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy
        entry: .venv/bin/mypy
        language: system
        types_or: [python, toml]
        files: ^(derive/|pyproject\.toml$)
        pass_filenames: false
