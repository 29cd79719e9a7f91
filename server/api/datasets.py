"""``GET /datasets``: the datasets a search may name (the catalog; ``synthetic`` is always there)."""

from __future__ import annotations

from fastapi import APIRouter

from core.catalog import list_datasets
from server.api.errors import AUTH_RESPONSES
from server.deps import CurrentTeam, SettingsDep
from server.schemas import DatasetOut

router = APIRouter(tags=["datasets"], responses=AUTH_RESPONSES)


@router.get("/datasets", response_model=list[DatasetOut])
def get_datasets(_team: CurrentTeam, settings: SettingsDep) -> list[DatasetOut]:
    """The datasets a search may name, by name."""
    return [DatasetOut(**spec.to_dict()) for spec in list_datasets(settings.datasets_dir)]
