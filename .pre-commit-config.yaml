# pre-commit (https://pre-commit.com): `pre-commit install` once, then the hooks run on
# every commit; `pre-commit run --all-files` runs them by hand. The same checks as
# .ci/run: ruff, and pyright in basic mode (pyproject.toml, [tool.pyright]).
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.6.9
    hooks:
      - id: ruff
  - repo: local
    hooks:
      # From the environment of `pip install -e ".[test]"` (pyright needs the package's
      # dependencies to resolve its imports), so a local hook rather than a mirror.
      - id: pyright
        name: pyright
        entry: pyright
        language: system
        types: [python]
        pass_filenames: false
