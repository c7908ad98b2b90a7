# `pip install pre-commit && pre-commit install`; `pre-commit run --all-files` checks the whole tree.
# Hooks as in LeRobot's own .pre-commit-config.yaml (ruff, typos). Keep the ruff rev equal to the ruff
# that the `test` extra installs, so the hook and `scripts/test.sh` agree on formatting.
default_language_version:
  python: python3.12

repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff-check
        args: [--fix, --exit-non-zero-on-fix]
      - id: ruff-format

  - repo: https://github.com/adhtruong/mirrors-typos
    rev: v1.47.2
    hooks:
      - id: typos
        args: [--force-exclude]
