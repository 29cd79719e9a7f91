"""create_app keeps the settings and orchestrator it is given."""

from __future__ import annotations

from server.main import create_app


def test_the_app_keeps_what_it_was_given(settings, orchestrator):
    app = create_app(settings, orchestrator=orchestrator)
    assert app.state.settings is settings and app.state.orchestrator is orchestrator
