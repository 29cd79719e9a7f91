"""``GET /worker/datasets/{snapshot}``: a dataset's files for a worker that lacks them, by their snapshot.

Workers only: the bearer must be a live worker token (``affnas worker-token create``); a team's
API key is refused with a 403. The snapshot names the files (:mod:`core.datasets.snapshot`):
the route finds a dataset some search recorded at that snapshot, checks that this machine's
copy is still at it, and streams exactly the files the fingerprint covers as a deterministic,
uncompressed tar (:mod:`core.datasets.transfer`), by path relative to the dataset's root. The
worker checks the fingerprint of what it unpacked before it trains on it.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import StreamingResponse

from core.datasets.catalog import SYNTHETIC, CatalogError, DatasetSpec, UnknownDatasetError, get_dataset
from core.datasets.layouts import DatasetError
from core.datasets.snapshot import DatasetFile, dataset_files, dataset_snapshot
from core.datasets.transfer import (
    BYTES_HEADER,
    DATASET_HEADER,
    FILES_HEADER,
    MEDIA_TYPE,
    ROUTE,
    tar_chunks,
    tar_length,
)
from core.settings import Settings
from server.api.errors import conflict, error_response, not_found
from server.deps import CurrentWorker, SettingsDep, StoreDep
from server.store import Store

router = APIRouter(tags=["worker"])

SNAPSHOT_PATTERN = "^[0-9a-f]{64}$"
Snapshot = Annotated[str, PathParam(pattern=SNAPSHOT_PATTERN,
                                    description="The dataset's snapshot fingerprint: 64 lowercase hex digits, as "
                                                "`GET /searches/{id}` reports `dataset_snapshot`")]
_HEADERS = {
    FILES_HEADER: {"description": "How many files the tar holds", "schema": {"type": "integer"}},
    BYTES_HEADER: {"description": "Bytes of file content the tar holds (tar headers not counted)",
                   "schema": {"type": "integer"}},
    DATASET_HEADER: {"description": "The dataset the files are of", "schema": {"type": "string"}},
}
RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {"description": "An uncompressed tar of the files the snapshot covers, by path relative to the "
                         "dataset's root (the same files give the same bytes)",
          "content": {MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}}, "headers": _HEADERS},
    401: error_response("Missing, invalid or revoked worker token", "invalid or revoked worker token"),
    403: error_response("A team's API key, not a worker token",
                        "a team key is not a worker token: this route serves workers only (...)"),
    404: error_response("No search recorded a dataset on disk at this snapshot",
                        "no search recorded a dataset at snapshot 5c1e…"),
    409: error_response("The API's copy of the dataset is no longer at this snapshot",
                        "the API's copy of dataset umd (/data/umd) is at snapshot 9a07…, not 5c1e…: its files "
                        "changed since a search recorded them"),
    503: error_response("The database is unreachable (try again; see Retry-After)",
                        "the database or the queue is unreachable; try again shortly"),
}


@router.get(ROUTE, response_class=StreamingResponse, responses=RESPONSES)
def fetch_dataset(snapshot: Snapshot, worker: CurrentWorker, store: StoreDep,
                  settings: SettingsDep) -> StreamingResponse:
    """Workers only: the files of the dataset recorded at a snapshot, as a tar (404 unknown, 409 changed)."""
    spec, files = _served_copy(store, settings, snapshot)
    headers = {FILES_HEADER: str(len(files)), BYTES_HEADER: str(sum(f.size for f in files)),
               DATASET_HEADER: spec.name, "Content-Length": str(tar_length(files)),
               "Content-Disposition": f'attachment; filename="{snapshot}.tar"'}
    return StreamingResponse(tar_chunks(files), media_type=MEDIA_TYPE, headers=headers)


def _served_copy(store: Store, settings: Settings, snapshot: str) -> tuple[DatasetSpec, list[DatasetFile]]:
    """The API's copy of a dataset recorded at ``snapshot`` that is still at it, and its files; else 404 or 409.

    The dataset is the one of this machine's catalog under the recorded name (the files the
    API fingerprinted when the search was submitted), checked against ``snapshot`` again now.
    """
    recorded = store.datasets_at_snapshot(snapshot)
    if not recorded:
        raise not_found(f"no search recorded a dataset at snapshot {snapshot}")
    on_disk = [dataset for dataset in recorded if dataset.kind != SYNTHETIC]
    if not on_disk:
        raise not_found(f"snapshot {snapshot} is of the built-in synthetic dataset: it has no files to fetch "
                        "(every worker generates it itself)")
    problems = []
    for dataset in on_disk:
        try:
            spec = get_dataset(dataset.name, settings.datasets_dir, every_team=True)
            now = dataset_snapshot(spec, settings.cache_dir)
        except UnknownDatasetError:
            problems.append(f"dataset {dataset.name} is no longer in this API's catalog")
            continue
        except (CatalogError, DatasetError, OSError) as exc:
            problems.append(f"the API's copy of dataset {dataset.name} cannot be read ({exc})")
            continue
        if now == snapshot:
            return spec, dataset_files(spec)
        problems.append(f"the API's copy of dataset {dataset.name} ({spec.path}) is at snapshot {now}, not "
                        f"{snapshot}: its files changed since a search recorded them")
    raise conflict("; ".join(problems) + "; nothing was served")
