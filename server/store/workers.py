"""What workers on other machines have of the API: worker tokens, and the datasets searches recorded by snapshot.

A worker token (``affnas_wt_…``) is stored as a team key is (:mod:`server.store.teams`): a
sha256 of it and a prefix that names it. It belongs to no team and opens one route only,
``GET /api/v1/worker/datasets/{snapshot}``; a team key opens every other route but that one.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import ColumnElement, select

from core.db.models import Dataset, Search, WorkerToken
from core.db.types import utcnow
from server.store.common import SessionStore
from server.store.teams import hash_key

TOKEN_PREFIX = "affnas_wt_"
TOKEN_PREFIX_CHARS = len(TOKEN_PREFIX) + 8
"""Leading characters of a token stored in the clear to name it (``affnas_wt_`` and 8 random ones)."""


@dataclass(frozen=True, slots=True)
class WorkerTokenInfo:
    id: int
    name: str
    token_prefix: str
    created_at: datetime
    revoked_at: datetime | None


@dataclass(frozen=True, slots=True)
class RecordedDataset:
    """A dataset a search recorded at some snapshot: its name and kind (the API resolves its files itself)."""

    name: str
    kind: str


def new_worker_token() -> str:
    return TOKEN_PREFIX + secrets.token_urlsafe(32)


def _info(row: WorkerToken) -> WorkerTokenInfo:
    return WorkerTokenInfo(row.id, row.name, row.token_prefix, row.created_at, row.revoked_at)


class WorkerStore(SessionStore):
    """Worker tokens, and the datasets recorded per snapshot."""

    def create_worker_token(self, name: str) -> tuple[WorkerTokenInfo, str]:
        """A new worker token named ``name`` (returned once, stored only as a hash)."""
        token = new_worker_token()
        with self.session_factory.begin() as session:
            row = WorkerToken(name=name, token_hash=hash_key(token), token_prefix=token[:TOKEN_PREFIX_CHARS])
            session.add(row)
            session.flush()
            return _info(row), token

    def list_worker_tokens(self) -> list[WorkerTokenInfo]:
        """Every worker token (prefix only), oldest first."""
        with self.session_factory() as session:
            return [_info(row) for row in session.scalars(select(WorkerToken).order_by(WorkerToken.id))]

    def revoke_worker_tokens(self, token_id_or_prefix: str) -> list[WorkerTokenInfo]:
        """Revoke the live token whose id, stored prefix (with or without ``affnas_wt_``) or whole text is given."""
        given = token_id_or_prefix.removesuffix("…")
        match: ColumnElement[bool]
        if given.isdigit():
            match = WorkerToken.id == int(given)
        elif len(given) > TOKEN_PREFIX_CHARS:
            match = WorkerToken.token_hash == hash_key(given)
        else:
            match = WorkerToken.token_prefix == (given if given.startswith(TOKEN_PREFIX) else TOKEN_PREFIX + given)
        with self.session_factory.begin() as session:
            rows = session.scalars(select(WorkerToken).where(match, WorkerToken.revoked_at.is_(None))).all()
            now = utcnow()
            for row in rows:
                row.revoked_at = now
            return [_info(row) for row in rows]

    def worker_for_token(self, token: str) -> WorkerTokenInfo | None:
        """The live (unrevoked) worker token ``token`` is."""
        with self.session_factory() as session:
            row = session.scalar(select(WorkerToken).where(WorkerToken.token_hash == hash_key(token),
                                                           WorkerToken.revoked_at.is_(None)))
            return _info(row) if row is not None else None

    def datasets_at_snapshot(self, snapshot: str) -> list[RecordedDataset]:
        """Every dataset some search recorded at ``snapshot``, by name (usually one)."""
        with self.session_factory() as session:
            rows = session.execute(
                select(Dataset.name, Dataset.kind).join(Search, Search.dataset_id == Dataset.id)
                .where(Search.dataset_snapshot == snapshot).distinct().order_by(Dataset.name)
            ).all()
            return [RecordedDataset(name, kind) for name, kind in rows]
