"""The SQL building blocks every transition uses."""

from __future__ import annotations

from typing import Any, cast

from sqlalchemy import CursorResult, Update
from sqlalchemy.orm import Session


def updated(session: Session, statement: Update) -> int:
    """Execute a conditional UPDATE; the number of rows it changed (0: the condition no longer held)."""
    result = session.execute(statement.execution_options(synchronize_session=False))
    return int(cast(CursorResult[Any], result).rowcount)
