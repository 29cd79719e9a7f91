"""Fixtures of the browser tests: headless Chromium (Playwright), a live server holding a finished search.

Chromium is the system's (``/usr/bin/chromium``, or ``AFFNAS_CHROMIUM``: :mod:`testkit.browser`):
Playwright's own browser download is not used. Without it the tests marked ``browser`` skip, or
fail under ``AFFNAS_REQUIRE_BROWSER=1`` (``scripts/test``). Screenshots go to ``$AFFNAS_TEST_OUTPUT/browser/``
(default: ``test-output/browser/`` under the repository root).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import httpx
import pytest

from testkit import browser as testkit_browser
from testkit.livehttp import serve_in_thread
from tests.support.finished import Finished, finished_search

if TYPE_CHECKING:
    from fastapi import FastAPI
    from playwright.sync_api import Browser, ConsoleMessage, Page

    from server.store import Store
    from tests.support.doubles import RecordingOrchestrator

ROOT = Path(__file__).resolve().parents[3]
VIEWPORT = {"width": 1280, "height": 900}
RENDER_TIMEOUT_MS = 20_000


def output_dir() -> Path:
    """Where the browser tests write their screenshots (made if missing)."""
    root = Path(os.environ.get("AFFNAS_TEST_OUTPUT") or ROOT / "test-output")
    path = root / "browser"
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    reason = testkit_browser.missing()  # reached only under AFFNAS_REQUIRE_BROWSER=1 (see tests/conftest.py)
    if reason is not None:
        pytest.fail(f"{reason} ({testkit_browser.REQUIRE_ENV}=1: these tests are the dashboard's evidence)")
    from playwright import sync_api  # a dev dependency: installed by scripts/setup

    executable = testkit_browser.chromium()
    with sync_api.sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=executable, headless=True)
        try:
            yield chromium
        finally:
            chromium.close()


@dataclass
class Tab:
    """A browser page with what its console and scripts reported."""

    page: Page
    base: str
    console_errors: list[str] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)

    def sign_in(self, key: str) -> None:
        """Keeps ``key`` in this browser as the sign-in page does (localStorage ``affnas.apiKey``)."""
        if not self.page.url.startswith(self.base + "/"):
            self.page.goto(self.base + "/signin")
        self.page.evaluate("key => window.localStorage.setItem('affnas.apiKey', key)", key)

    def open(self, path: str, expect: str = "true") -> None:
        """Navigates to ``path`` and waits until its script has drawn it (``body[data-rendered]``)."""
        self.page.goto(self.base + path)
        self.wait_rendered(expect)

    def wait_rendered(self, expect: str = "true") -> None:
        self.page.wait_for_selector("body[data-rendered]", state="attached", timeout=RENDER_TIMEOUT_MS)
        rendered = self.page.evaluate("document.body.dataset.rendered")
        main = self.page.inner_text("main")
        assert rendered == expect, f"{self.page.url} rendered {rendered!r}: {main[:500]}"

    def screenshot(self, name: str) -> Path:
        path = output_dir() / f"{name}.png"
        self.page.screenshot(path=str(path), full_page=True)
        return path

    def assert_clean(self, allowed: tuple[str, ...] = ()) -> None:
        """No script error, and no console error but the lines starting with one of ``allowed``."""
        unexpected = [m for m in self.console_errors if not m.startswith(allowed)]
        assert not self.page_errors, self.page_errors
        assert not unexpected, unexpected


@dataclass(frozen=True)
class Live:
    """The live server and the finished search it holds (one per test module: tests add to it, never reset it)."""

    base: str
    finished: Finished
    store: Store
    orchestrator: RecordingOrchestrator
    app: FastAPI

    def api(self, key: str | None = None) -> httpx.Client:
        return httpx.Client(base_url=self.base + "/api/v1", timeout=30,
                            headers={"Authorization": f"Bearer {key or self.finished.team_key}"})

    def get(self, path: str, key: str | None = None, **params: Any) -> Any:
        with self.api(key) as client:
            response = client.get(path, params=params)
            response.raise_for_status()
            return response.json()


@pytest.fixture(scope="module")
def live(pg_session_url: str, _redis_db: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    """A live server on the session's PostgreSQL database (emptied first) holding a finished search.

    Module-scoped, so that the browser keeps plotly.js compiled from one test to the next (its
    cache is keyed by the server's address): parsing the 4.8 MB bundle afresh costs about a second.
    """
    from core.db.session import session_factory_for
    from core.settings import Settings
    from server.main import create_app
    from server.store import Store
    from testkit import services
    from tests.conftest import truncate_all
    from tests.support.doubles import RecordingOrchestrator

    truncate_all(pg_session_url)
    data_dir = tmp_path_factory.mktemp("dashboard") / "data"
    settings = Settings(data_dir=data_dir, database_url=pg_session_url, redis_url=services.redis_url(_redis_db))
    store = Store(session_factory_for(settings))
    orchestrator = RecordingOrchestrator(store)
    finished = finished_search(store, settings.artifacts_dir)
    app = create_app(settings, orchestrator=orchestrator)
    with serve_in_thread(app) as base:
        yield Live(base, finished, store, orchestrator, app)


@pytest.fixture(scope="module")
def shared_page(browser: Browser, live: Live) -> Iterator[Page]:
    """One page for the module's tests: a tab keeps plotly.js compiled from one navigation to the next
    (a new tab parses the 4.8 MB bundle afresh, about a second each time)."""
    context = browser.new_context(viewport=VIEWPORT)  # type: ignore[arg-type]
    page = context.new_page()
    yield page
    context.close()


@pytest.fixture
def new_tab(shared_page: Page, live: Live) -> Iterator[Callable[[], Tab]]:
    """``new_tab()``: the module's page on the live server, with nothing in localStorage (no key kept), and
    what its console and scripts report from now on; the recording orchestrator's lists are emptied."""
    live.orchestrator.started.clear()
    live.orchestrator.cancelled.clear()
    listeners: list[tuple[str, Callable[..., None]]] = []

    def make() -> Tab:
        assert not listeners, "one tab per test"
        page = shared_page
        tab = Tab(page, live.base)
        page.goto(live.base + "/signin")  # this origin (an HTML page: an SVG document would fetch /favicon.ico)
        page.evaluate("window.localStorage.clear()")
        page.unroute_all()

        def on_console(message: ConsoleMessage) -> None:
            if message.type == "error":
                where = message.location.get("url") if message.location else None
                tab.console_errors.append(f"{message.text} (at {where} on {tab.page.url})")

        def on_page_error(error: Any) -> None:
            tab.page_errors.append(str(error))

        listeners.extend([("console", on_console), ("pageerror", on_page_error)])
        for event, listener in listeners:
            page.on(event, listener)  # type: ignore[call-overload]
        return tab

    yield make
    for event, listener in listeners:
        shared_page.remove_listener(event, listener)
    shared_page.unroute_all()
