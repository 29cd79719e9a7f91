"""The command-line client's argument types and server options (``--url``/``--key``), shared by its commands."""

from __future__ import annotations

import argparse
import math
import os

from affnas.client import DEFAULT_URL, Client


# -- argument types ------------------------------------------------------------------------
def number(text: str, integer: bool = False) -> float:
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text.strip()!r} is not {'an integer' if integer else 'a number'}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text.strip()!r} is not a finite number")
    return value


def numbers(text: str, integer: bool = False) -> list[float]:
    """``0.25,1`` → ``[0.25, 1.0]`` (integers if ``integer``; their range is the server's to check)."""
    values = []
    for part in text.split(","):
        try:
            values.append(number(part, integer))
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentTypeError(f"{exc} (give e.g. {'1,2,4' if integer else '0.25,1,2'})") from None
    return values


def multipliers(text: str) -> list[float]:
    """``0.25,1`` → ``[0.25, 1.0]``: the Flops multipliers of ``--multipliers``."""
    return numbers(text)


def search_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"a search id is a positive integer, not {text!r}")
    return value


def interval(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.1 <= value <= 3600:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds in [0.1, 3600]")
    return value


# -- the server ----------------------------------------------------------------------------
def server_options() -> argparse.ArgumentParser:
    """The options every client command takes: ``--url`` and ``--key``."""
    server = argparse.ArgumentParser(add_help=False)
    group = server.add_argument_group("server")
    group.add_argument("--url", default=None, help=f"the affnas server (default: $AFFNAS_URL, else {DEFAULT_URL})")
    group.add_argument("--key", default=None, help="the team's API key (default: $AFFNAS_KEY)")
    return server


def server_url(args: argparse.Namespace) -> str:
    return str(args.url or os.environ.get("AFFNAS_URL") or DEFAULT_URL)


def client_of(args: argparse.Namespace) -> Client:
    """The client of ``--url``/``--key``, else of ``AFFNAS_URL``/``AFFNAS_KEY``."""
    return Client(server_url(args), args.key if args.key is not None else os.environ.get("AFFNAS_KEY"))
