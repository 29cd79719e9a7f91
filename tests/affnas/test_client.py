""":mod:`affnas.client` and the status screen: URLs and keys, answers that are not the API's, terminal redraws.

The servers here are real HTTP servers: the API itself, or a stand-in app (named as such)
that answers as a server that is not affnas would.
"""

from __future__ import annotations

import io
from collections.abc import Iterator

import pytest
from fastapi import FastAPI
from fastapi.responses import PlainTextResponse

from affnas.cli import main
from affnas.client import ApiError, Client, check_key, normalise_url
from affnas.client_arguments import multipliers
from affnas.client_commands import Screen, bar
from core.states import SearchStatus
from server.main import create_app
from testkit.livehttp import serve_in_thread


def not_affnas() -> FastAPI:
    """A stand-in for some other web server on the URL: JSON of another shape, and a bare 500 page."""
    app = FastAPI()

    @app.get("/api/v1/searches/1")
    def other_json() -> dict[str, str]:
        return {"hello": "world"}

    @app.get("/api/v1/searches/2")
    def bare_500() -> PlainTextResponse:
        return PlainTextResponse("<h1>Bad gateway</h1>\n upstream down", status_code=502)

    return app


@pytest.fixture(scope="module")
def other_server() -> Iterator[str]:
    with serve_in_thread(not_affnas()) as url:
        yield url


def test_the_client_reads_the_api(settings, orchestrator, team_key):
    with serve_in_thread(create_app(settings, orchestrator=orchestrator)) as base, \
            Client(base + "/api/v1/", team_key) as client:
        search = client.submit({"dataset": "synthetic", "flops_multipliers": [0.5], "generations": 1,
                                "children": 1, "epochs": 1})
        assert search["status"] == SearchStatus.QUEUED and len(search["runs"]) == 1
        assert client.search(search["id"])["runs"][0]["best"] is None
        assert client.cancel(search["id"])["status"] == SearchStatus.CANCELLED
        with pytest.raises(ApiError, match="has already finished") as refused:
            client.cancel(search["id"])
        assert refused.value.exit_status == 2
        with pytest.raises(ApiError, match=r"search_id: Input should be less than or equal to"):
            client.search(2**40)


def test_an_answer_that_is_not_the_apis_exits_1(capsys, other_server):
    assert main(["status", "1", "--url", other_server, "--key", "k"]) == 1
    err = capsys.readouterr().err
    assert "answered something else than the API's" in err and "Traceback" not in err


def test_a_5xx_page_is_quoted_and_exits_1(capsys, other_server):
    assert main(["results", "2", "--url", other_server, "--key", "k"]) == 1
    err = capsys.readouterr().err
    assert "the server failed (502: <h1>Bad gateway</h1> upstream down)" in err


@pytest.mark.parametrize(("url", "normal"), [
    ("http://127.0.0.1:8000", "http://127.0.0.1:8000"),
    ("http://127.0.0.1:8000/", "http://127.0.0.1:8000"),
    ("https://nas.example.org/api/v1/", "https://nas.example.org"),
    ("http://host/prefix/", "http://host/prefix"),
])
def test_urls_are_normalised(url, normal):
    assert normalise_url(url) == normal


@pytest.mark.parametrize("url", ["localhost:8000", "ftp://host", "http://", ""])
def test_a_url_that_is_not_http_is_refused_naming_the_option(url):
    with pytest.raises(ApiError, match="--url"):
        normalise_url(url)


@pytest.mark.parametrize("key", [None, "", "  ", "clé", "a b"])
def test_a_missing_or_malformed_key_is_refused_naming_the_option(key):
    with pytest.raises(ApiError, match="--key"):
        check_key(key)


def test_multipliers_are_a_comma_separated_list():
    assert multipliers("0.25,1, 2") == [0.25, 1.0, 2.0]


def test_bars_fill_with_the_share_done():
    assert bar(0, 4, width=8) == "[........] 0/4"
    assert bar(3, 12, width=8) == "[##......] 3/12"
    assert bar(12, 12, width=8) == "[########] 12/12"
    assert bar(0, 0, width=4) == "[....] 0/0"


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_terminal_is_redrawn_in_place_and_a_pipe_gets_blocks():
    tty = Terminal()
    screen = Screen(tty)
    screen.show(["one", "two"])
    screen.show(["three"])
    assert tty.getvalue() == "\x1b[2Kone\n\x1b[2Ktwo\n\x1b[J" + "\x1b[2F\x1b[2Kthree\n\x1b[J"
    pipe = io.StringIO()
    screen = Screen(pipe)
    screen.show(["one", "two"])
    screen.show(["three"])
    assert pipe.getvalue() == "one\ntwo\n\nthree\n"
