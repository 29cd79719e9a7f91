"""Path and query parameters shared by the routers, bounded by the columns they are compared with.

Ids are 32-bit columns in the database: an id outside ``1..2**31 - 1`` names nothing that
can exist, and is refused with a 422 before any query runs (PostgreSQL would refuse to
compare it and answer an error). Offsets are bounded the same way.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Path, Query

from core.db.models import ID_MAX

SearchId = Annotated[int, Path(ge=1, le=ID_MAX, description="Search id")]
RunId = Annotated[int, Path(ge=1, le=ID_MAX, description="Run id")]
FinalId = Annotated[int, Path(ge=1, le=ID_MAX, description="Final model id")]
CandidateId = Annotated[int, Path(ge=1, le=ID_MAX, description="Candidate id")]
Offset = Annotated[int, Query(ge=0, le=ID_MAX, description="Items to skip")]
