"""The self-contained HTML report of a search: the dashboard's search-page plots and tables in one file.

The file embeds its data (the search and its candidate columns, and a pareto search's front, as the API
answers them),
plotly.js and the dashboard's own scripts and styles, so it opens without a network and
draws exactly what the search page draws. The only URLs it spells are links back to the
server (``server_url``): inlined scripts are written with ``:\\/\\/`` for ``://`` (the same
characters to JavaScript), so the URIs that plotly.js merely holds as strings (SVG
namespaces, map-tile services it would use only for map traces, which no report draws)
do not read as addresses the file would reach for.
"""

from __future__ import annotations

import re
from datetime import UTC, datetime
from functools import cache
from importlib.metadata import PackageNotFoundError, version

from server.dashboard.assets import PLOTLY_JS, read_asset
from server.dashboard.vocabulary import script_json, vocabulary
from server.schemas.candidates import CandidateColumns
from server.schemas.front import FrontOut
from server.schemas.searches import SearchOut

REPORT_SCRIPTS = (PLOTLY_JS, "common.js", "charts.js", "front.js", "searchview.js", "report.js")
_SCRIPT_END = re.compile(r"</(script)", re.IGNORECASE)


def inline_script(source: str) -> str:
    """JavaScript source made safe to sit inside an inline ``<script>`` element, with the same meaning."""
    return _SCRIPT_END.sub(r"<\\/\1", source).replace("<!--", "<\\!--").replace("://", ":\\/\\/")


@cache
def _inlined_assets() -> tuple[str, str]:
    """The report's script elements and stylesheet: read and escaped once per process (they never change)."""
    scripts = "\n".join(f"<script>\n{inline_script(read_asset(name))}\n</script>" for name in REPORT_SCRIPTS)
    return scripts, read_asset("style.css").replace("</", "<\\/")


def _version() -> str:
    try:
        return version("affnas")
    except PackageNotFoundError:
        return "unknown"


def render_report(search: SearchOut, columns: CandidateColumns, server_url: str, front: FrontOut | None = None) -> str:
    """The report of ``search`` as one HTML document; its links lead to the dashboard at ``server_url``. A pareto
    search's ``front`` (``GET /searches/{id}/front``) is drawn as the search page draws it (None: no front)."""
    data = {
        "search": search.model_dump(mode="json"),
        "columns": columns.model_dump(mode="json"),
        "front": front.model_dump(mode="json") if front is not None else None,
        "server_url": server_url.rstrip("/"),
        "generated_at": datetime.now(UTC).isoformat(),
        "version": _version(),
    }
    scripts, style = _inlined_assets()
    return (
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>affnas report: search {search.id} ({search.status})</title>\n<style>\n{style}\n</style>\n</head>\n"
        f"<body data-page=\"report\">\n<header class=\"topbar\"><span class=\"brand\">affnas</span>"
        f"<span>report of search {search.id}</span></header>\n"
        "<main id=\"main\"><noscript>This report draws its plots and tables with JavaScript.</noscript></main>\n"
        f"<script type=\"application/json\" id=\"affnas-vocabulary\">{script_json(vocabulary())}</script>\n"
        f"<script type=\"application/json\" id=\"affnas-report\">{script_json(data)}</script>\n"
        f"{scripts}\n</body>\n</html>\n"
    )
