"""Small stand-ins for the API's collaborators (the end-to-end tests in tests/e2e use the real ones)."""

from __future__ import annotations

from dataclasses import dataclass, field

from server.store import Store


@dataclass
class RecordingOrchestrator:
    """Records the calls the API makes; ``cancel_search`` marks the search cancelled as the real one does."""

    store: Store
    started: list[int] = field(default_factory=list)
    cancelled: list[int] = field(default_factory=list)

    def start_search(self, search_id: int) -> None:
        self.started.append(search_id)

    def cancel_search(self, search_id: int) -> None:
        self.cancelled.append(search_id)
        self.store.mark_search_cancelled(search_id, "cancelled by request")
