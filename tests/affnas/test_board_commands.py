"""`affnas board-agent` and `affnas tflm-measure` refuse bad command lines before they touch a queue.

The agent's work itself (claiming and measuring through the real board queue) is tested in
tests/board_agent/test_agent.py.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

AFFNAS = Path(sys.executable).with_name("affnas")


def test_board_agent_refuses_a_bad_command_line(settings):
    env = {**os.environ, "AFFNAS_DATABASE_URL": settings.resolved_database_url}
    proc = subprocess.run([str(AFFNAS), "board-agent", "--command", "python3 'unbalanced"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--command: No closing quotation" in proc.stderr
    proc = subprocess.run([str(AFFNAS), "board-agent", "--command", "true", "--timeout", "0"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--timeout" in proc.stderr


def test_tflm_measure_refuses_what_is_not_a_model(tmp_path):
    missing = subprocess.run([str(AFFNAS), "tflm-measure", str(tmp_path / "none.tflite")], capture_output=True,
                             text=True, timeout=120)
    assert missing.returncode == 2 and "no such file" in missing.stderr
    junk = tmp_path / "junk.tflite"
    junk.write_bytes(b"not a flatbuffer")
    proc = subprocess.run([str(AFFNAS), "tflm-measure", str(junk)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "junk.tflite: not a model TensorFlow Lite Micro can run" in proc.stderr
