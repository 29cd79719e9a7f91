"""Golden files: an answer compared with the one recorded before, timestamps masked.

``AFFNAS_UPDATE_GOLDEN=1`` rewrites the files instead of comparing (and skips the test,
so that a rewrite is never mistaken for a pass); review the diff before committing it.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import pytest

TIMESTAMP = re.compile(r'"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?(Z|[+-]\d\d:\d\d)?"')


def check_golden(path: Path, value: Any) -> None:
    """``value`` as indented JSON (timestamps masked) equals the text of ``path``."""
    text = TIMESTAMP.sub('"<timestamp>"', json.dumps(value, indent=1)) + "\n"
    if os.environ.get("AFFNAS_UPDATE_GOLDEN") == "1":
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        pytest.skip(f"wrote {path}")
    assert text == path.read_text(encoding="utf-8"), f"the answer differs from {path}"
