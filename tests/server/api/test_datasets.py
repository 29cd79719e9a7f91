"""GET /datasets: the catalog, synthetic always first among the built-ins."""

from __future__ import annotations

from core.datasets.catalog import register_dataset
from tests.server.api.helpers import API


def test_lists_the_builtin_and_registered_datasets(api_client, auth, settings, tmp_path):
    assert api_client.get(f"{API}/datasets", headers=auth).json() == [
        {"name": "synthetic", "kind": "synthetic", "path": None, "options": {}, "private": False,
         "counts": {"images": 3000, "train": 2040, "val": 360, "test": 600}, "class_balance": None}]
    root = tmp_path / "iit"
    root.mkdir()
    register_dataset("iit", "iit_aff", root, settings.datasets_dir, {"size": 10})
    listed = api_client.get(f"{API}/datasets", headers=auth).json()
    assert [d["name"] for d in listed] == ["iit", "synthetic"]
    assert listed[0] == {"name": "iit", "kind": "iit_aff", "path": str(root.resolve()), "options": {"size": 10},
                         "private": False, "counts": None, "class_balance": None}
