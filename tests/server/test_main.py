"""create_app: the default orchestrator is the real one, and its absence is an error, not a fallback."""

from __future__ import annotations

import sys

import pytest

from server.main import create_app


def test_a_missing_orchestrator_module_is_a_clear_error(settings, monkeypatch):
    monkeypatch.setitem(sys.modules, "server.orchestrator", None)
    with pytest.raises(RuntimeError, match=r"server\.orchestrator is missing"):
        create_app(settings)


def test_the_app_keeps_what_it_was_given(settings, orchestrator):
    app = create_app(settings, orchestrator=orchestrator)
    assert app.state.settings is settings and app.state.orchestrator is orchestrator
