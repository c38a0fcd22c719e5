"""The Python API's documented examples run as written (doctests), and importing auvtune
loads none of its heavy modules."""

from __future__ import annotations

import doctest
import subprocess
import sys

import pytest

import auvtune.api
import auvtune.settings.schema


@pytest.mark.parametrize("module", [auvtune.api, auvtune.settings.schema],
                         ids=lambda m: m.__name__)
def test_examples_run(module):
    failures, tried = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert tried > 0 and failures == 0


def test_import_is_lazy():
    code = ("import sys, auvtune; heavy = [m for m in ('numpy', 'pydantic', 'auvtune.api') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_lazy_names_are_the_api():
    import auvtune

    assert auvtune.tune is auvtune.api.tune
    assert auvtune.RunSettings is auvtune.settings.schema.RunSettings
    with pytest.raises(AttributeError):
        auvtune.not_there  # noqa: B018


def test_analyse_is_the_deprecated_spelling_of_analyze(monkeypatch):
    import auvtune.api

    monkeypatch.setattr(auvtune.api, "analyze", lambda *args, **kwargs: (args, kwargs))
    with pytest.warns(DeprecationWarning, match="use auvtune.analyze"):
        assert auvtune.analyse("v.toml", inner="lqr") == (("v.toml",), {"inner": "lqr"})
