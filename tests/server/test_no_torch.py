"""The API server process never imports torch, TensorFlow nor the worker package; nor does the board agent."""

from __future__ import annotations

import json
import subprocess
import sys

PROGRAM = """
import json, sys
from server.main import create_app
from core.settings import Settings
import affnas.server_commands, core.orchestrator, core.reconciler
app = create_app(Settings(data_dir=sys.argv[1], database_url=sys.argv[2], redis_url=sys.argv[3]))
app.openapi()
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in HEAVY)))
"""
HEAVY = ("torch", "worker", "torchvision", "tensorflow", "keras", "ai_edge_litert", "tflite_micro")
PROGRAM = f"HEAVY = {HEAVY!r}\n" + PROGRAM

AGENT = f"""
import json, sys
HEAVY = {HEAVY!r}
import affnas.board_commands, board_agent.agent, core.board
from affnas.cli import build_parser
build_parser()
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in HEAVY)))
"""


def test_creating_the_app_imports_no_torch(settings):
    args = [str(settings.data_dir), settings.resolved_database_url, str(settings.redis_url)]
    out = subprocess.run([sys.executable, "-c", PROGRAM, *args], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.splitlines()[-1]) == []


def test_the_board_agent_imports_no_torch_nor_tensorflow():
    """A lab machine wired to a board needs neither: the agent only moves files and runs the team's command."""
    out = subprocess.run([sys.executable, "-c", AGENT], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.splitlines()[-1]) == []
