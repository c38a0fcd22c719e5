"""Shared fixtures: the shipped vehicle and an in-process CLI runner."""

from __future__ import annotations

import pytest

from auvtune.cli.main import main
from auvtune.model.vehicle import default_vehicle_path, load_vehicle


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle()


@pytest.fixture
def vehicle_text():
    return default_vehicle_path().read_text(encoding="utf-8")


@pytest.fixture
def run_cli(capsys):
    """Run ``auvtune ARGS`` in-process; return (exit code, stdout, stderr)."""

    def run(*args: str):
        try:
            main(list(args))
        except SystemExit as exc:
            code = exc.code
        else:  # pragma: no cover - main always exits
            code = None
        out, err = capsys.readouterr()
        return code, out, err

    return run
