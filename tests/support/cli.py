"""The command line in a test's own process."""

from __future__ import annotations

import pytest

from affnas.cli import main


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """``affnas ARGV`` in this process: exit status, stdout, stderr (argparse's exits included)."""
    try:
        status = main(list(argv))
    except SystemExit as exc:
        status = int(exc.code or 0)
    out, err = capsys.readouterr()
    return status, out, err
