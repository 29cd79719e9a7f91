"""core.logs: JSON lines on stderr, ids bound per context, and uvicorn's loggers in the same format."""

from __future__ import annotations

import io
import json
import logging
import logging.config
import sys
import threading
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from typing import Any

import httpx
import pytest
import uvicorn

from core.logs import configure_logging, log_context, uvicorn_log_config

LOGGERS = ("", "uvicorn", "uvicorn.error", "uvicorn.access")
"""The loggers these tests reconfigure (``""``: the root logger)."""


@pytest.fixture(autouse=True)
def restored_loggers() -> Iterator[None]:
    """Put back the handlers, level and propagation of every logger a test reconfigured."""
    saved = {name: (logging.getLogger(name), list(logging.getLogger(name).handlers), logging.getLogger(name).level,
                    logging.getLogger(name).propagate) for name in LOGGERS}
    try:
        yield
    finally:
        for logger, handlers, level, propagate in saved.values():
            for handler in logger.handlers:
                if handler not in handlers:
                    handler.close()
            logger.handlers[:] = handlers
            logger.setLevel(level)
            logger.propagate = propagate


def lines(capsys: pytest.CaptureFixture[str]) -> list[dict[str, Any]]:
    """Every line written to stderr since the last call, each parsed as JSON (a line that is not fails)."""
    return [json.loads(line) for line in capsys.readouterr().err.splitlines()]


def test_a_line_is_one_json_object_with_the_fields(capsys):
    configure_logging()
    logging.getLogger("affnas.test").warning("trained %d children", 3)
    [line] = lines(capsys)
    assert set(line) == {"time", "level", "logger", "message"}
    assert line["level"] == "WARNING" and line["logger"] == "affnas.test" and line["message"] == "trained 3 children"
    logged_at = datetime.fromisoformat(line["time"])
    assert logged_at.utcoffset() == timedelta(0)
    assert abs(datetime.now(UTC) - logged_at) < timedelta(minutes=1)


def test_the_level_is_honoured(capsys):
    configure_logging("warning")
    log = logging.getLogger("affnas.test")
    log.info("left out")
    log.error("kept")
    assert [line["message"] for line in lines(capsys)] == ["kept"]


def test_ids_come_from_the_context_and_from_extra(capsys):
    configure_logging()
    log = logging.getLogger("affnas.test")
    with log_context(search_id=3, run_id=7):
        log.info("in the context")
        log.info("with extra", extra={"candidate_id": 11, "job_id": "affnas-cand-11-a0", "run_id": 8})
    log.info("outside", extra={"job_id": "affnas-final-2-a1"})
    inside, extra, outside = lines(capsys)
    assert (inside["search_id"], inside["run_id"]) == (3, 7) and "candidate_id" not in inside
    assert extra["search_id"] == 3 and extra["candidate_id"] == 11 and extra["job_id"] == "affnas-cand-11-a0"
    assert extra["run_id"] == 8  # one call's extra wins over the block's id, for that line
    assert outside["job_id"] == "affnas-final-2-a1" and "search_id" not in outside and "run_id" not in outside


def test_contexts_nest_and_restore(capsys):
    configure_logging()
    log = logging.getLogger("affnas.test")
    with log_context(search_id=1, job_id="affnas-cand-5-a0"):
        with log_context(candidate_id=5, job_id="affnas-cand-5-a1", run_id=None):
            log.info("inner")
        log.info("outer again")
    log.info("after")
    inner, outer, after = lines(capsys)
    assert {k: inner[k] for k in ("search_id", "candidate_id", "job_id")} == {
        "search_id": 1, "candidate_id": 5, "job_id": "affnas-cand-5-a1"}
    assert "run_id" not in inner  # None leaves an id out
    assert outer["job_id"] == "affnas-cand-5-a0" and "candidate_id" not in outer
    assert not {"search_id", "run_id", "candidate_id", "job_id"} & set(after)


def test_a_block_restores_its_ids_when_it_raises(capsys):
    configure_logging()
    with pytest.raises(RuntimeError), log_context(search_id=9):
        raise RuntimeError("boom")
    logging.getLogger("affnas.test").info("after")
    [after] = lines(capsys)
    assert "search_id" not in after


def test_unknown_ids_are_a_type_error_naming_them():
    with pytest.raises(TypeError, match=r"unknown ids: generation, searchid"):
        log_context(search_id=1, searchid=1, generation=2)


def test_contexts_do_not_leak_between_threads(capsys):
    configure_logging()
    log = logging.getLogger("affnas.test")
    both_inside = threading.Barrier(3)
    logged = threading.Barrier(3)

    def bound(search_id: int) -> None:
        with log_context(search_id=search_id):
            both_inside.wait(5)  # every thread is inside its block before any logs
            log.info("thread %d", search_id)
            logged.wait(5)  # and stays inside until all have logged

    def unbound() -> None:
        both_inside.wait(5)
        log.info("thread without ids")
        logged.wait(5)

    threads = [threading.Thread(target=bound, args=(1,)), threading.Thread(target=bound, args=(2,)),
               threading.Thread(target=unbound)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(10)
    ids = {line["message"]: line.get("search_id") for line in lines(capsys)}
    assert ids == {"thread 1": 1, "thread 2": 2, "thread without ids": None}


def test_exceptions_are_included(capsys):
    configure_logging()
    with log_context(candidate_id=4):
        try:
            raise ValueError("a broken batch")
        except ValueError:
            logging.getLogger("affnas.test").exception("training failed")
    [line] = lines(capsys)
    assert line["message"] == "training failed" and line["candidate_id"] == 4
    assert line["exc_info"].startswith("Traceback (most recent call last):")
    assert line["exc_info"].rstrip().endswith("ValueError: a broken batch")


def test_lines_go_to_the_stderr_of_the_moment(monkeypatch):
    """A stream swapped in after configuring (a capture, a redirect) gets the lines, not the one of the start."""
    configure_logging()
    later = io.StringIO()
    monkeypatch.setattr(sys, "stderr", later)
    logging.getLogger("affnas.test").info("after the swap")
    assert json.loads(later.getvalue())["message"] == "after the swap"


def test_configuring_twice_writes_one_line_per_record(capsys):
    configure_logging()
    configure_logging("DEBUG")
    logging.getLogger("affnas.test").debug("once")
    assert [line["message"] for line in lines(capsys)] == ["once"]


def test_the_uvicorn_config_writes_uvicorns_lines_as_json(capsys):
    logging.config.dictConfig(uvicorn_log_config())
    logging.getLogger("uvicorn.error").info("Started server process [%d]", 42)
    logging.getLogger("server.api.errors").warning("from the app")  # the root logger: the app's own loggers
    started, app = lines(capsys)
    assert (started["logger"], started["message"]) == ("uvicorn.error", "Started server process [42]")
    assert (app["logger"], app["level"]) == ("server.api.errors", "WARNING")


def test_uvicorn_serving_with_the_config_logs_requests_as_json(capsys):
    """A real uvicorn server started with the config: its access log line for a request is JSON."""

    async def app(scope: dict[str, Any], receive: Any, send: Any) -> None:
        assert scope["type"] == "http"
        await send({"type": "http.response.start", "status": 204, "headers": []})
        await send({"type": "http.response.body", "body": b""})

    config = uvicorn.Config(app, host="127.0.0.1", port=0, lifespan="off", log_config=uvicorn_log_config())
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        for _ in range(500):
            if server.started:
                break
            thread.join(0.01)
        assert server.started
        port = server.servers[0].sockets[0].getsockname()[1]
        assert httpx.get(f"http://127.0.0.1:{port}/ping?x=1").status_code == 204
    finally:
        server.should_exit = True
        thread.join(10)
    access = [line for line in lines(capsys) if line["logger"] == "uvicorn.access"]
    assert len(access) == 1
    assert access[0]["level"] == "INFO" and '"GET /ping?x=1 HTTP/1.1" 204' in access[0]["message"]
