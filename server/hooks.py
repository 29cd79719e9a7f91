"""What the API needs from the orchestrator (``core.orchestrator`` implements it)."""

from __future__ import annotations

from typing import Protocol


class Orchestrator(Protocol):
    """The generation loop as the API calls it, always after the API's transaction committed."""

    def start_search(self, search_id: int) -> None:
        """Spawn generation 1 of every run of a committed ``queued`` search and enqueue its children."""
        ...

    def cancel_search(self, search_id: int) -> None:
        """Withdraw the search's queued jobs and mark the search, its runs and its queued rows cancelled."""
        ...
