# The same gates as `make lint` and CI: ruff's checks, its formatter and mypy on src/.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check
        language: system
        types: [python]
      - id: mypy
        name: mypy src
        entry: .venv/bin/mypy src
        language: system
        types: [python]
        pass_filenames: false
