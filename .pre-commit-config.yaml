# Optional: `pip install pre-commit && pre-commit install` runs the linter of `make test` on each commit.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.8.4
    hooks:
      - id: ruff
