# pre-commit install: ruff's lint and format checks before every commit, with the project's own
# ruff (make venv / make test install it into .venv), so the hooks need no download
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
