"""The board command's contract (core.board): its one JSON line read, every other outcome a named failure."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from core.board import parse_command, parse_reading, run_command
from testkit.waiting import process_ended, wait_until


def test_the_last_non_empty_line_is_the_reading():
    out = 'flashing... done\n{"latency_s": 0.41, "ram_bytes": 1234, "flash_bytes": 5678}\n\n'
    reading = parse_reading(out)
    assert (reading.latency_s, reading.ram_bytes, reading.flash_bytes) == (0.41, 1234, 5678)


@pytest.mark.parametrize(("out", "message"), [
    ("", "printed nothing on standard output"),
    ("board says hi", "not JSON"),
    ("[1, 2, 3]", "not a JSON object"),
    ('{"latency_s": 0.4, "ram_bytes": 1}', "flash_bytes: Field required"),
    ('{"latency_s": -1, "ram_bytes": 1, "flash_bytes": 2}', "latency_s: Input should be greater than 0"),
    ('{"latency_s": 0.4, "ram_bytes": "1", "flash_bytes": 2}', "ram_bytes: Input should be a valid integer"),
    ('{"latency_s": 0.4, "ram_bytes": 1, "flash_bytes": 2, "extra": 3}', "extra: Extra inputs are not permitted"),
])
def test_anything_else_is_refused_with_what_is_wrong(out, message):
    with pytest.raises(ValueError, match=message):
        parse_reading(out)


def test_the_command_line_is_split_without_a_shell():
    assert parse_command("python3 'my measure.py' --port /dev/ttyACM0") == [
        "python3", "my measure.py", "--port", "/dev/ttyACM0"]
    with pytest.raises(ValueError, match="--command: empty"):
        parse_command("  ")
    with pytest.raises(ValueError, match="--command: No closing quotation"):
        parse_command("python3 'unbalanced")


def _script(tmp_path: Path, body: str) -> list[str]:
    path = tmp_path / "board.py"
    path.write_text("import sys, time\n" + body)
    return [sys.executable, str(path)]


def test_the_model_path_is_the_last_argument(tmp_path):
    model = tmp_path / "model.tflite"
    model.write_bytes(b"x" * 321)
    argv = _script(tmp_path, "import os\np = sys.argv[-1]\n"
                   "print('{\"latency_s\": 0.5, \"ram_bytes\": 7, \"flash_bytes\": %d}' % os.path.getsize(p))\n"
                   "print('note', file=sys.stderr)\n")
    outcome = run_command(argv, model, timeout_s=30)
    assert outcome.error is None and outcome.reading is not None
    assert outcome.reading.flash_bytes == 321 and outcome.stderr.strip() == "note"


def test_a_crash_keeps_its_exit_status_and_stderr(tmp_path):
    argv = _script(tmp_path, "print('st-flash: no board found', file=sys.stderr)\nsys.exit(3)\n")
    outcome = run_command(argv, tmp_path / "m.tflite", timeout_s=30)
    assert outcome.reading is None
    assert outcome.error == "the board command exited with status 3"
    assert "no board found" in outcome.stderr


def test_a_hang_is_stopped_at_the_timeout_with_its_children(tmp_path):
    """The command and the process it started are stopped: the child is seen running first, and gone after."""
    pid_file = tmp_path / "child.pid"
    child = tmp_path / "child.py"
    child.write_text("import os, time\n"
                     f"open({str(pid_file) + '.tmp'!r}, 'w').write(str(os.getpid()))\n"
                     f"os.replace({str(pid_file) + '.tmp'!r}, {str(pid_file)!r})\ntime.sleep(600)\n")
    argv = _script(tmp_path, "import os, subprocess\n"
                   f"subprocess.Popen([sys.executable, {str(child)!r}])\n"
                   f"while not os.path.exists({str(pid_file)!r}):\n    time.sleep(0.01)\n"
                   "print('waiting for the board', file=sys.stderr, flush=True)\ntime.sleep(600)\n")
    outcome = run_command(argv, tmp_path / "m.tflite", timeout_s=3)
    assert outcome.reading is None
    assert outcome.error == "the board command did not finish within 3 s and was stopped"
    assert "waiting for the board" in outcome.stderr  # printed once its child ran: the child was alive
    pid = int(pid_file.read_text())
    wait_until(lambda: process_ended(pid), timeout_s=10,
               message=f"the board command's child (pid {pid}) to be stopped with its process group")


def test_a_command_that_cannot_start_is_a_failure(tmp_path):
    outcome = run_command([str(tmp_path / "no-such-tool")], tmp_path / "m.tflite", timeout_s=5)
    assert outcome.reading is None and outcome.error.startswith("the board command could not be started")
