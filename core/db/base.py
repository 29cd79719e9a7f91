"""The declarative base of the SQL schema and the constraints its tables share (:mod:`core.db.models`).

A status column is checked against its enum of :mod:`core.states`; a search's strategy,
mutation reach and fidelity columns are checked for the *form* of a registered name
(:data:`search_space.registry.NAME_PATTERN`), not for the names themselves: the names are
the registries' (:mod:`search_space.registry`), a name registered later needs no migration,
and the application accepts only registered names (the request schema and
:func:`core.planner.searches.create_search` check them).
"""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import JSON, CheckConstraint, MetaData
from sqlalchemy.ext.compiler import compiles
from sqlalchemy.orm import DeclarativeBase
from sqlalchemy.sql.compiler import SQLCompiler
from sqlalchemy.sql.elements import ColumnElement
from sqlalchemy.types import Boolean

from core.db.types import UTCDateTime
from search_space.registry import MAX_NAME_LENGTH

ID_MAX = 2**31 - 1
"""The largest id (ids are 32-bit integer columns on PostgreSQL)."""

NAMING_CONVENTION: dict[str, str] = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def status_check(enum: type[StrEnum]) -> CheckConstraint:
    """``status IN (...)`` with exactly the values of ``enum``, in their declared order."""
    allowed = ", ".join(f"'{member.value}'" for member in enum)
    return CheckConstraint(f"status IN ({allowed})", name="status")


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map = {datetime: UTCDateTime(), dict[str, Any]: JSON(), list[Any]: JSON()}


class NameForm(ColumnElement[bool]):
    """SQL: ``column`` is a registered name's form, ``[a-z][a-z0-9_]*`` of at most 16 characters, on either backend."""

    inherit_cache = False
    type = Boolean()

    def __init__(self, column: str) -> None:
        self.column = column


@compiles(NameForm, "postgresql")
def _name_form_postgresql(element: NameForm, compiler: SQLCompiler, **kw: Any) -> str:
    return f"{element.column} ~ '^[a-z][a-z0-9_]{{0,{MAX_NAME_LENGTH - 1}}}$'"


@compiles(NameForm)
def _name_form_sqlite(element: NameForm, compiler: SQLCompiler, **kw: Any) -> str:
    return (f"{element.column} GLOB '[a-z]*' AND {element.column} NOT GLOB '*[^a-z0-9_]*' "
            f"AND length({element.column}) <= {MAX_NAME_LENGTH}")


def name_check(column: str) -> CheckConstraint:
    """The CHECK that ``column`` holds a name of a registry's form (:class:`NameForm`), named after the column."""
    return CheckConstraint(NameForm(column), name=column)
