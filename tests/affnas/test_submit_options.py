"""``affnas submit``'s options, derived from the server's OpenAPI document (``submit_options.submit_parser``).

A field added to the request model is an option with no change to the command line: shown
here with the four throwaway fields of :mod:`tests.support.throwaway_request`, parsed from
their document, and submitted to a stand-in API (real HTTP) that takes them. The real API's
options are tested in ``test_client_commands.py``.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from affnas.submit_options import SUBMIT_ROUTE, flags_of, submit_body, submit_parser
from core.request_fields import RequestField, request_fields
from testkit.livehttp import serve_in_thread
from tests.support.cli import run
from tests.support.throwaway_request import THROWAWAY_DEFAULTS, throwaway_api, throwaway_document

REQUIRED = ("--dataset", "synthetic", "--generations", "1", "--children", "1", "--epochs", "1")
CHOSEN = ("--throwaway-choice", "spicy", "--throwaway-choices", "sight,touch", "--throwaway-flag",
          "--throwaway-count", "7")
CHOSEN_VALUES = {"throwaway_choice": "spicy", "throwaway_choices": ["sight", "touch"], "throwaway_flag": True,
                 "throwaway_count": 7}



@pytest.fixture(scope="module")
def fields() -> list[RequestField]:
    return request_fields(throwaway_document(), *SUBMIT_ROUTE)


def body_of(fields: list[RequestField], *argv: str) -> dict[str, Any]:
    return submit_body(fields, submit_parser(fields).parse_args(argv))


def test_each_kind_of_field_is_an_option_whose_value_is_the_fields_json(fields):
    body = body_of(fields, *REQUIRED, *CHOSEN, "--multipliers", "0.5,1", "--lr", "0.01", "--penalty", "val_loss",
                   "--search-space", '{"num_blocks": {"high": 4}}', "--no-inherit")
    assert body == {"dataset": "synthetic", "generations": 1, "children": 1, "epochs": 1, **CHOSEN_VALUES,
                    "flops_multipliers": [0.5, 1.0], "lr": 0.01, "penalty": "val_loss",
                    "search_space": {"num_blocks": {"high": 4}}, "inherit": False}
    assert body_of(fields, "--no-throwaway-flag", "--throwaway-choices", "")["throwaway_flag"] is False


def test_an_option_left_out_is_left_to_the_server(fields):
    assert body_of(fields, "--dataset", "synthetic") == {"dataset": "synthetic"}


def test_every_field_is_an_option_and_its_help_says_what_the_document_does(fields):
    text = " ".join(submit_parser(fields).format_help().split())
    for field in fields:
        assert flags_of(field)[0] in text, field.name
    assert "--throwaway-choice {plain,spicy} A throwaway enum [default: plain]" in text
    assert "--throwaway-choices {sight,sound,touch}[,...] A throwaway list of an enum [default: sight,sound]" in text
    assert "--throwaway-flag, --no-throwaway-flag A throwaway boolean [default: false]" in text
    assert "--throwaway-count N A throwaway bounded integer [1–9; default: 3]" in text


def test_a_field_named_like_a_server_option_is_an_option_of_its_own():
    document = {"paths": {"/x": {"post": {"requestBody": {"content": {"application/json": {"schema": {
        "type": "object", "properties": {"url": {"type": "string"}, "key": {"type": "integer"}}}}}}}}}}
    fields = request_fields(document, "post", "/x")
    assert [flags_of(f) for f in fields] == [("--field-url",), ("--field-key",)]
    parser = submit_parser(fields)
    options = parser.parse_args(["--url", "http://elsewhere", "--field-url", "u", "--field-key", "3"])
    assert submit_body(fields, options) == {"url": "u", "key": 3} and options.url == "http://elsewhere"


# -- against a stand-in API that takes the throwaway fields ------------------------------------
@pytest.fixture(scope="module")
def throwaway_server() -> Iterator[tuple[str, list[dict[str, Any]]]]:
    received: list[dict[str, Any]] = []
    with serve_in_thread(throwaway_api(received)) as url:
        yield url, received



def test_a_field_added_to_the_request_model_is_an_option_of_submit(capsys, throwaway_server):
    url, received = throwaway_server
    received.clear()
    status, out, err = run(capsys, "submit", "--url", url, "--key", "k", *REQUIRED, *CHOSEN)
    assert (status, out, err) == (0, "1\n", "")
    assert {name: received[0][name] for name in CHOSEN_VALUES} == CHOSEN_VALUES
    status, out, _ = run(capsys, "submit", "--url", url, "--key", "k", *REQUIRED)
    assert status == 0
    assert {name: received[1][name] for name in THROWAWAY_DEFAULTS} == THROWAWAY_DEFAULTS  # the API's defaults

    status, out, err = run(capsys, "submit", "--url", url, "--key", "k", *REQUIRED, "--throwaway-count", "99",
                           "--throwaway-choice", "bland", "--throwaway-choices", "sight,smell")
    assert (status, out) == (2, "")  # the API's own messages, each with the option that sets the field
    assert "throwaway_count: Input should be less than or equal to 9 (--throwaway-count)" in err
    assert "throwaway_choice: Input should be 'plain' or 'spicy' (--throwaway-choice)" in err
    assert "throwaway_choices.1: Input should be 'sight', 'sound' or 'touch' (--throwaway-choices)" in err
    assert len(received) == 2


def test_submit_help_lists_the_fields_of_the_server_it_asks(capsys, throwaway_server):
    url, _ = throwaway_server
    status, out, _ = run(capsys, "submit", "--url", url, "--help")
    assert status == 0
    assert all(flag in out for flag in ("--throwaway-choice", "--throwaway-choices", "--throwaway-flag",
                                        "--throwaway-count"))
