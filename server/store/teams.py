"""Teams and their API keys: the only rows the API writes itself (a key is stored only as a hash)."""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass

from sqlalchemy import ColumnElement, select
from sqlalchemy.orm import Session

from core.db.models import ApiKey, Team
from core.db.types import utcnow
from server.store.common import SessionStore

KEY_PREFIX = "affnas_"
KEY_PREFIX_CHARS = len(KEY_PREFIX) + 8
"""Leading characters of a key stored in the clear to name it (``affnas_`` and 8 random ones)."""


@dataclass(frozen=True, slots=True)
class TeamInfo:
    id: int
    name: str


@dataclass(frozen=True, slots=True)
class KeyInfo:
    id: int
    team: str
    key_prefix: str
    revoked: bool


def hash_key(key: str) -> str:
    """The stored form of an API key: sha256, hex."""
    return hashlib.sha256(key.encode("utf-8")).hexdigest()


def new_api_key() -> str:
    return KEY_PREFIX + secrets.token_urlsafe(32)


class TeamStore(SessionStore):
    """Teams and keys."""

    def create_team(self, name: str) -> tuple[TeamInfo, str]:
        """A new team and its first API key (returned once, stored only as a hash)."""
        with self.session_factory.begin() as session:
            if session.scalar(select(Team.id).where(Team.name == name)) is not None:
                raise ValueError(f"name: team {name!r} already exists")
            team = Team(name=name)
            session.add(team)
            session.flush()
            key = _add_key(session, team.id)
            return TeamInfo(team.id, team.name), key

    def issue_key(self, team_name: str) -> str:
        """Another API key for an existing team."""
        with self.session_factory.begin() as session:
            team_id = session.scalar(select(Team.id).where(Team.name == team_name))
            if team_id is None:
                raise LookupError(f"team: no team named {team_name!r}")
            return _add_key(session, team_id)

    def revoke_keys(self, key_prefix_or_id: str) -> list[KeyInfo]:
        """Revoke the live key whose id, stored prefix (with or without ``affnas_``) or whole text is given."""
        with self.session_factory.begin() as session:
            prefix = key_prefix_or_id.removesuffix("…")
            if not prefix.startswith(KEY_PREFIX):
                prefix = KEY_PREFIX + prefix
            match: ColumnElement[bool] = ApiKey.key_prefix == prefix
            if key_prefix_or_id.isdigit():
                match = ApiKey.id == int(key_prefix_or_id)
            elif len(key_prefix_or_id) > KEY_PREFIX_CHARS:
                match = ApiKey.key_hash == hash_key(key_prefix_or_id)
            rows = session.execute(
                select(ApiKey, Team.name).join(Team).where(match, ApiKey.revoked_at.is_(None))
            ).all()
            now = utcnow()
            for key, _ in rows:
                key.revoked_at = now
            return [KeyInfo(key.id, team, key.key_prefix, True) for key, team in rows]

    def list_keys(self) -> list[KeyInfo]:
        """Every key of every team (prefix only), teams in name order."""
        with self.session_factory() as session:
            rows = session.execute(select(ApiKey, Team.name).join(Team).order_by(Team.name, ApiKey.id)).all()
            return [KeyInfo(k.id, team, k.key_prefix, k.revoked_at is not None) for k, team in rows]

    def list_teams(self) -> list[TeamInfo]:
        with self.session_factory() as session:
            return [TeamInfo(t.id, t.name) for t in session.scalars(select(Team).order_by(Team.name))]

    def team_for_key(self, key: str) -> TeamInfo | None:
        """The team a live (unrevoked) key belongs to."""
        with self.session_factory() as session:
            row = session.execute(
                select(Team.id, Team.name).join(ApiKey, ApiKey.team_id == Team.id)
                .where(ApiKey.key_hash == hash_key(key), ApiKey.revoked_at.is_(None))
            ).first()
            return TeamInfo(row.id, row.name) if row is not None else None


def _add_key(session: Session, team_id: int) -> str:
    key = new_api_key()
    session.add(ApiKey(team_id=team_id, key_hash=hash_key(key), key_prefix=key[:KEY_PREFIX_CHARS]))
    return key
