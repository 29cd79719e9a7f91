"""A team's board command: run it on one model file and read its one JSON line.

The contract of the command ``affnas board-agent --command CMD`` runs (docs/deploy.md):

- it gets the model's ``.tflite`` path as its last argument (``CMD`` is split like a shell
  command line, without a shell);
- it flashes the board, measures, and prints **one JSON line** on standard output,
  ``{"latency_s": 0.41, "ram_bytes": 123456, "flash_bytes": 234567}`` (the last non-empty
  line of its output is read; lines before it, a flashing tool's chatter, are ignored);
- a non-zero exit status, no such line, a line that is not that object, or running longer
  than the timeout is a failed measurement; the reason and the tail of its standard error
  are kept.

Torch-free: a lab machine wired to a board needs neither torch nor TensorFlow.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from core.results import BoardReading

STDERR_TAIL_CHARS = 4000
"""How much of the end of a command's standard error is kept with its measurement."""
STDOUT_LIMIT_BYTES = 1 << 20
"""A command printing more than this on standard output is cut there (its last line is then read from the cut)."""


@dataclass(frozen=True, slots=True)
class CommandOutcome:
    """How one run of the board command went: its reading, or the reason it has none; its stderr's tail."""

    reading: BoardReading | None
    error: str | None
    stderr: str


def parse_command(command: str) -> list[str]:
    """``CMD`` as an argument list; ``ValueError`` naming the problem when it is empty or unbalanced."""
    try:
        argv = shlex.split(command)
    except ValueError as exc:
        raise ValueError(f"--command: {exc} in {command!r}") from exc
    if not argv:
        raise ValueError("--command: empty; give the command that flashes and measures a model")
    return argv


def parse_reading(stdout: str) -> BoardReading:
    """The reading in the last non-empty line of ``stdout``; ``ValueError`` saying what is wrong with it."""
    lines = [line.strip() for line in stdout.splitlines() if line.strip()]
    if not lines:
        raise ValueError("printed nothing on standard output; expected one JSON line "
                         '{"latency_s": ..., "ram_bytes": ..., "flash_bytes": ...}')
    last = lines[-1]
    shown = last if len(last) <= 200 else last[:200] + "…"
    try:
        value = json.loads(last)
    except json.JSONDecodeError as exc:
        raise ValueError(f"its last output line is not JSON ({exc.msg}): {shown!r}") from None
    if not isinstance(value, dict):
        raise ValueError(f"its last output line is not a JSON object: {shown!r}")
    try:
        return BoardReading.model_validate(value)
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(str(p) for p in e['loc']) or 'line'}: {e['msg']}" for e in exc.errors())
        raise ValueError(f"its JSON line is not a measurement ({problems}): {shown!r}") from None


def run_command(argv: list[str], model_path: Path, timeout_s: float) -> CommandOutcome:
    """Run ``argv + [model_path]`` for at most ``timeout_s`` seconds; its reading or why there is none.

    The command runs in its own process group, so a timeout stops it and whatever it started.
    """
    try:
        process = subprocess.Popen([*argv, str(model_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   stdin=subprocess.DEVNULL, start_new_session=True)
    except OSError as exc:
        return CommandOutcome(None, f"the board command could not be started: {exc}", "")
    try:
        out, err = process.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        _kill_group(process)
        out, err = process.communicate()
        return CommandOutcome(None, f"the board command did not finish within {timeout_s:g} s and was stopped",
                              _tail(err))
    stderr = _tail(err)
    if process.returncode != 0:
        how = (f"was killed by signal {-process.returncode}" if process.returncode < 0
               else f"exited with status {process.returncode}")
        return CommandOutcome(None, f"the board command {how}", stderr)
    try:
        reading = parse_reading(out[:STDOUT_LIMIT_BYTES].decode("utf-8", errors="replace"))
    except ValueError as exc:
        return CommandOutcome(None, f"the board command {exc}", stderr)
    return CommandOutcome(reading, None, stderr)


def _kill_group(process: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError):  # it ended meanwhile
        os.killpg(process.pid, signal.SIGKILL)


def _tail(data: bytes) -> str:
    text = data.decode("utf-8", errors="replace")
    return text[-STDERR_TAIL_CHARS:]
