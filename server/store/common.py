"""What every resource's store shares: its session factory, and queries used inside a transaction."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import Select, select
from sqlalchemy.orm import Session, sessionmaker

from core.db.models import Dataset, DeviceProfileRow, Search


class SessionStore:
    """A store on the SQL database of ``session_factory``: each public method is one transaction."""

    def __init__(self, session_factory: sessionmaker[Session]) -> None:
        self.session_factory = session_factory


def owns(session: Session, team_id: int, search_id: int) -> bool:
    """Whether the team has the search."""
    return session.scalar(select(Search.id).where(Search.id == search_id, Search.team_id == team_id)) is not None


def search_select() -> Select[Search, str, DeviceProfileRow]:
    return (
        select(Search, Dataset.name, DeviceProfileRow)
        .join(Dataset, Search.dataset_id == Dataset.id)
        .join(DeviceProfileRow, Search.device_id == DeviceProfileRow.id)
    )


def device_names(session: Session, rows: Sequence[Any]) -> dict[int, str]:
    """The names of the device profiles that judged ``rows`` (candidates), by profile id."""
    ids = {row.device_profile_id for row in rows if row.device_profile_id is not None}
    if not ids:
        return {}
    return dict(session.execute(select(DeviceProfileRow.id, DeviceProfileRow.name)
                                .where(DeviceProfileRow.id.in_(ids))).all())
