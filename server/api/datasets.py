"""``/datasets``: the datasets a team's searches may name, and a team's own uploaded datasets.

``GET /datasets`` lists the built-in ``synthetic``, the public datasets (``affnas dataset
add``) and the asking team's uploads. ``POST /datasets`` takes ``multipart/form-data``:
``name``, ``kind`` (``umd``, ``iit_aff``, ``folder``) and ``archive`` (a ``.zip`` or
``.tar.gz`` of that layout). The archive streams into a temporary file under the data
directory (at most ``AFFNAS_MAX_UPLOAD_BYTES``, else 413), then is unpacked, checked and
registered in the threadpool by :func:`core.dataset_upload.add_uploaded_dataset`; the
event loop only moves bytes.
"""

from __future__ import annotations

from functools import partial
from typing import Any

from fastapi import APIRouter, HTTPException, Request, status
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from starlette.requests import ClientDisconnect

from core.archives import ArchiveError, UnpackLimits
from core.catalog import CatalogEntry, CatalogError, catalog_entries
from core.dataset_check import DatasetProblems
from core.dataset_upload import UPLOAD_KINDS, DatasetExists, add_uploaded_dataset, check_upload_request, upload_file
from core.settings import Settings
from server.api.errors import AUTH_RESPONSES, conflict, error_response, invalid, invalid_many
from server.deps import CurrentTeam, SettingsDep
from server.limits import BodyTooLarge
from server.schemas.datasets import ClassBalance, DatasetCounts, DatasetOut
from server.uploads import FileTooLarge, FormError, FormReader

router = APIRouter(tags=["datasets"], responses=AUTH_RESPONSES)

UPLOAD_PATH = "/datasets"
TEXT_FIELDS = ("name", "kind")
FILE_FIELD = "archive"
UPLOAD_BODY: dict[str, Any] = {"requestBody": {"required": True, "content": {"multipart/form-data": {"schema": {
    "type": "object", "required": ["name", "kind", "archive"], "additionalProperties": False,
    "properties": {
        "name": {"type": "string", "pattern": "^[a-z0-9][a-z0-9_.-]{0,63}$",
                 "description": "The new dataset's name (unique across every team)"},
        "kind": {"type": "string", "enum": list(UPLOAD_KINDS), "description": "The archive's layout"},
        "archive": {"type": "string", "format": "binary",
                    "description": "A .zip or .tar.gz of the dataset in its published layout, at most "
                                   "AFFNAS_MAX_UPLOAD_BYTES (512 MiB by default)"},
    }}}}}}
def archive_too_large(max_bytes: int) -> str:
    return f"archive: over {max_bytes} bytes; this server takes archives of at most that (AFFNAS_MAX_UPLOAD_BYTES)"


UPLOAD_RESPONSES: dict[int | str, dict[str, Any]] = {
    409: error_response("The name is taken (by a built-in dataset or any team's)",
                         "name: a dataset named 'umd-mine' already exists; choose another name"),
    413: error_response("The archive is over AFFNAS_MAX_UPLOAD_BYTES", archive_too_large(512 * 1024**2)),
    422: {"description": "A form, archive or dataset refused: each error names the field, member or file",
          "content": {"application/json": {"schema": {"$ref": "#/components/schemas/HTTPValidationError"}}}},
}


def describe(entry: CatalogEntry) -> DatasetOut:
    return DatasetOut(
        **entry.spec.to_dict(), private=entry.team_id is not None,
        counts=DatasetCounts(**entry.counts) if entry.counts is not None else None,
        class_balance=ClassBalance(**entry.class_balance) if entry.class_balance is not None else None,
    )


@router.get("/datasets", response_model=list[DatasetOut])
def get_datasets(team: CurrentTeam, settings: SettingsDep) -> list[DatasetOut]:
    """The datasets a search may name, by name: built-in, public, and your team's uploads."""
    return [describe(entry) for entry in catalog_entries(settings.datasets_dir, team_id=team.id)]


@router.post(UPLOAD_PATH, status_code=status.HTTP_201_CREATED, response_model=DatasetOut,
             responses=UPLOAD_RESPONSES, openapi_extra=UPLOAD_BODY)
async def upload_dataset(request: Request, team: CurrentTeam, settings: SettingsDep) -> DatasetOut:
    """Upload a dataset (multipart: name, kind, archive) that only your team lists and uses.

    The archive is refused with a 422 naming the member or file: an unsafe member (an
    absolute path, `..`, a link, a device), contents over the unpacking limits, images and
    labels that do not pair, cannot be read or hold unknown label values, too few images
    for the splits. Nothing of a refused upload is kept.
    """
    with upload_file(settings.datasets_dir) as archive:
        try:
            reader = FormReader(request.headers.get("content-type", ""), fields=TEXT_FIELDS, file_field=FILE_FIELD,
                                file_path=archive, max_file_bytes=settings.max_upload_bytes,
                                before_file=partial(_check_early, settings))
            async for chunk in request.stream():
                await run_in_threadpool(reader.feed, chunk)
            fields = await run_in_threadpool(reader.finish)
            entry = await run_in_threadpool(
                add_uploaded_dataset, archive, name=fields["name"], kind=fields["kind"], team_id=team.id,
                datasets_dir=settings.datasets_dir, limits=upload_limits(settings), cache_dir=settings.cache_dir)
        except (FileTooLarge, BodyTooLarge):
            raise HTTPException(status.HTTP_413_CONTENT_TOO_LARGE,
                                detail=archive_too_large(settings.max_upload_bytes)) from None
        except FormError as exc:
            raise invalid_many(list(exc.errors)) from None
        except ClientDisconnect:
            raise HTTPException(status.HTTP_400_BAD_REQUEST, detail="the client went away mid-upload") from None
        except DatasetExists as exc:
            raise conflict(str(exc)) from None
        except CatalogError as exc:
            raise _field_error(str(exc)) from None
        except ArchiveError as exc:
            raise invalid(("body", FILE_FIELD), str(exc)) from None
        except DatasetProblems as exc:
            raise invalid_many([(("body", FILE_FIELD), problem) for problem in exc.problems]) from None
    return describe(entry)


def upload_limits(settings: Settings) -> UnpackLimits:
    return UnpackLimits(unpacked_bytes=settings.max_unpacked_bytes, members=settings.max_upload_members,
                        member_bytes=settings.max_member_bytes, ratio=settings.max_unpack_ratio)


def _check_early(settings: Settings, fields: dict[str, str]) -> None:
    """Name and kind, when they came before the archive: refused before its bytes are read."""
    if all(name in fields for name in TEXT_FIELDS):
        check_upload_request(fields["name"], fields["kind"], settings.datasets_dir)


def _field_error(message: str) -> RequestValidationError:
    """A :class:`CatalogError` (``"name: ..."`` or ``"kind: ..."``) as a 422 naming its field."""
    field = message.split(":", 1)[0]
    return invalid(("body", field if field in TEXT_FIELDS else FILE_FIELD), message)
