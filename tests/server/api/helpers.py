"""Request bodies and lookups shared by the API tests."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from core.db.models import Base

API = "/api/v1"


def search_body(**changes: Any) -> dict[str, Any]:
    """A small valid search request, with ``changes`` applied."""
    body: dict[str, Any] = {"dataset": "synthetic", "flops_multipliers": [0.5, 1.0], "generations": 2,
                            "children": 3, "epochs": 1, "seed": 7}
    body.update(changes)
    return body


def row_counts(factory: sessionmaker[Session]) -> dict[str, int]:
    """Rows per table."""
    with factory() as session:
        return {t.name: session.scalar(select(func.count()).select_from(t)) or 0 for t in Base.metadata.sorted_tables}
