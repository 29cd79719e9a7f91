"""The dashboard's pages: one HTML shell each, naming the scripts that fill it.

A shell holds no team data: its scripts read the JSON API with the key the browser
signed in with (``static/api.js``), so a page is the same for every team and every
visitor, and a key never reaches the server except in the API's ``Authorization`` header.
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from dataclasses import dataclass
from string import Template
from typing import Any

from server.dashboard.assets import PLOTLY_JS
from server.dashboard.vocabulary import script_json, vocabulary

CONTENT_SECURITY_POLICY = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' blob: data:; "
    "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
)
"""Scripts, styles, images and API calls from this server only (plotly.js sets inline styles; overlays and
downloads are ``blob:`` URLs of API answers)."""

SECURITY_HEADERS = {
    "Content-Security-Policy": CONTENT_SECURITY_POLICY,
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
    "Cache-Control": "no-cache",
}

COMMON_SCRIPTS = ("common.js", "api.js")
CHART_SCRIPTS = (PLOTLY_JS, "charts.js")


@dataclass(frozen=True, slots=True)
class Page:
    title: str
    scripts: tuple[str, ...]
    """Scripts after the common ones, in order."""


PAGES: dict[str, Page] = {
    "signin": Page("Sign in", ("signin.js",)),
    "searches": Page("Searches", ("searches.js",)),
    "search": Page("Search", (*CHART_SCRIPTS, "front.js", "searchview.js", "search.js")),
    "candidate": Page("Candidate", (*CHART_SCRIPTS, "candidate.js")),
    "final": Page("Final model", (*CHART_SCRIPTS, "final.js")),
}

_SHELL = Template("""<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>$title · affnas</title>
<link rel="icon" href="/static/favicon.svg" type="image/svg+xml">
<link rel="stylesheet" href="/static/style.css">
</head>
<body data-page="$page"$ids>
<header class="topbar"><a class="brand" href="/">affnas</a><nav id="nav" aria-label="account"></nav></header>
<main id="main"><p class="muted">Loading…</p></main>
<script type="application/json" id="affnas-vocabulary">$vocabulary</script>
$scripts
</body>
</html>
""")


def render_page(name: str, words: Mapping[str, Any] | None = None, **ids: int) -> str:
    """The HTML of page ``name``; ``ids`` (``search_id=3``) become ``data-`` attributes its script reads, ``words``
    join the vocabulary (the same for every team: the submit form's fields, say)."""
    page = PAGES[name]
    scripts = [*COMMON_SCRIPTS, *page.scripts]
    attributes = "".join(f' data-{key.replace("_", "-")}="{int(value)}"' for key, value in ids.items())
    words = {**vocabulary(), **(words or {})}
    return _SHELL.substitute(
        title=html.escape(page.title), page=name, ids=attributes, vocabulary=script_json(words),
        scripts="\n".join(f'<script src="/static/{name}"></script>' for name in scripts),
    )
