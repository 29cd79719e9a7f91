"""The web dashboard: HTML pages at ``/`` (outside the API), their scripts and styles, and plotly.js.

Pages are shells: a header, a ``<main>`` and the scripts that fill it from the JSON API
with the team key the browser holds (:mod:`server.dashboard.pages`). Every asset comes
from this package or from the installed ``plotly`` package (:mod:`server.dashboard.assets`);
nothing is loaded from anywhere else.
"""

from server.dashboard.routes import dashboard_router

__all__ = ["dashboard_router"]
