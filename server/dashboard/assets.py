"""The dashboard's static files: this package's ``static/`` folder and the plotly.js bundle.

plotly.js is the file the ``plotly`` Python package ships (``package_data/plotly.min.js``);
it is found on disk, without importing the package.
"""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

STATIC_DIR = Path(__file__).resolve().parent / "static"
PLOTLY_JS = "plotly.min.js"

MEDIA_TYPES = {".js": "text/javascript", ".css": "text/css", ".svg": "image/svg+xml"}


class MissingAsset(RuntimeError):
    """An asset the dashboard needs is not installed."""


@cache
def plotly_js_path() -> Path:
    """The plotly.js bundle of the installed ``plotly`` package."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise MissingAsset("the dashboard needs the 'plotly' package (it ships plotly.js): pip install plotly")
    path = Path(next(iter(spec.submodule_search_locations))) / "package_data" / PLOTLY_JS
    if not path.is_file():
        raise MissingAsset(f"the 'plotly' package has no {PLOTLY_JS} at {path}")
    return path


def static_names() -> frozenset[str]:
    """The file names ``/static/<name>`` serves."""
    return frozenset(p.name for p in STATIC_DIR.iterdir() if p.suffix in MEDIA_TYPES) | {PLOTLY_JS}


def asset_path(name: str) -> Path | None:
    """The file behind ``/static/<name>``, or ``None`` for a name that is not an asset."""
    if name == PLOTLY_JS:
        return plotly_js_path()
    if name not in static_names():
        return None
    return STATIC_DIR / name


def media_type(name: str) -> str:
    return MEDIA_TYPES[Path(name).suffix]


def read_asset(name: str) -> str:
    """The text of an asset (for the self-contained report)."""
    path = asset_path(name)
    if path is None:
        raise MissingAsset(f"no dashboard asset named {name!r}")
    return path.read_text(encoding="utf-8")
