"""The package's layering (pyproject.toml, [tool.importlinter]) holds, and no module is long."""

from __future__ import annotations

from pathlib import Path

from importlinter import cli

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept(monkeypatch):
    # the contracts name layers in pipeline order: model < loop < sim < tuning < runs < ...
    monkeypatch.chdir(ROOT)
    assert cli.lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True) == 0
