"""`affnas board-agent` (measure final models on a board) and `affnas tflm-measure` (a reference board command)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from affnas.errors import CommandError


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def add_parser(sub: Any) -> None:
    from board_agent.agent import DEFAULT_TIMEOUT_S

    p = sub.add_parser(
        "board-agent", help="measure final models on a board wired to this machine",
        description="Take measurement jobs from the board queue and run CMD on each final model's .tflite: "
                    "the model path is its last argument, and it prints one JSON line "
                    '{"latency_s": ..., "ram_bytes": ..., "flash_bytes": ...}. See docs/deploy.md.')
    p.add_argument("--command", required=True, metavar="CMD",
                   help="the command that flashes and measures one model (split like a shell command line)")
    p.add_argument("--timeout", type=_positive_float, default=DEFAULT_TIMEOUT_S, metavar="S",
                   help=f"seconds CMD may run before it is stopped and the measurement failed "
                        f"(default {DEFAULT_TIMEOUT_S:g})")
    p.add_argument("--name", default=None, help="agent name recorded with each measurement (default: host and pid)")
    p.add_argument("--burst", action="store_true", help="exit when the board queue is empty")
    p.set_defaults(handler=run_board_agent)

    p = sub.add_parser(
        "tflm-measure", help="measure a .tflite in TensorFlow Lite Micro on this host; print one JSON line",
        description="A board command for `affnas board-agent` that needs no board: it runs the model in the "
                    "TensorFlow Lite Micro interpreter on this host (needs affnas[tflite]) and prints "
                    '{"latency_s", "ram_bytes", "flash_bytes"}: host seconds per inference, the arena TFLM '
                    "allocates and the file size.")
    p.add_argument("model", metavar="MODEL.tflite")
    p.set_defaults(handler=run_tflm_measure)


def run_board_agent(args: argparse.Namespace) -> int:
    from board_agent.agent import run_agent
    from core.board import parse_command

    try:
        argv = parse_command(args.command)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    return run_agent(argv, timeout_s=args.timeout, name=args.name, burst=bool(args.burst))


def run_tflm_measure(args: argparse.Namespace) -> int:
    path = Path(args.model)
    if not path.is_file():
        raise CommandError(f"{args.model}: no such file")
    from worker.tflite import TFLiteUnavailable, measure_file

    try:
        reading = measure_file(path)
    except TFLiteUnavailable as exc:
        raise CommandError(str(exc)) from None
    except Exception as exc:  # the runtime's parser and interpreter raise many kinds; each is this answer
        reason = str(exc).splitlines()[0][:300] if str(exc) else type(exc).__name__
        raise CommandError(f"{args.model}: not a model TensorFlow Lite Micro can run ({reason})") from None
    print(json.dumps(reading))
    return 0
