"""The Store's team, key and search writes, on PostgreSQL and SQLite."""

from __future__ import annotations

import threading

import pytest
from sqlalchemy import func, select

from core.datasets.catalog import BUILTIN, DatasetSpec
from core.db.models import Dataset, DeviceProfileRow, Run, Search
from core.orchestrator import create_search
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from server.store.teams import KEY_PREFIX_CHARS, hash_key
from server.submission import new_search


def test_team_names_are_unique(store):
    store.create_team("alpha")
    with pytest.raises(ValueError, match="already exists"):
        store.create_team("alpha")


def test_keys_are_revoked_by_id_prefix_or_whole_key(store):
    team, first = store.create_team("keys")
    second, third = store.issue_key("keys"), store.issue_key("keys")
    assert len({first, second, third}) == 3
    assert all(store.team_for_key(k) == team for k in (first, second, third))
    by_id = store.list_keys()[0].id
    assert [k.id for k in store.revoke_keys(str(by_id))] == [by_id]
    assert store.team_for_key(first) is None
    assert len(store.revoke_keys(second[:KEY_PREFIX_CHARS])) == 1
    assert len(store.revoke_keys(third)) == 1
    assert store.revoke_keys(third) == []
    assert [k.revoked for k in store.list_keys()] == [True, True, True]
    assert store.team_for_key("affnas_" + "x" * 43) is None
    with pytest.raises(LookupError):
        store.issue_key("nobody")


def test_prefix_without_the_affnas_part_works(store):
    _, key = store.create_team("short-prefix")
    assert len(store.revoke_keys(key[len("affnas_"):KEY_PREFIX_CHARS])) == 1
    assert hash_key(key) != key


def _request(**changes):
    body = {"dataset": "synthetic", "flops_multipliers": [0.25, 6.0], "generations": 3, "children": 2, "epochs": 1}
    return SearchRequest(**{**body, **changes})


def test_create_search_writes_the_search_its_runs_and_snapshots(store):
    team, _ = store.create_team("writer")
    request = _request(seed=5)
    search_id = create_search(store.session_factory, new_search(team.id, request, BUILTIN["synthetic"],
                                                                STM32F746G_DISCO, request.resolved_space()))
    with store.session_factory() as session:
        search = session.get_one(Search, search_id)
        assert (search.status, search.seed, search.recipe["seed"]) == ("queued", 5, 5)
        assert search.request == {"dataset": "synthetic", "flops_multipliers": [0.25, 6.0], "generations": 3,
                                  "children": 2, "epochs": 1, "seed": 5}
        runs = session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.id)).all()
        assert [(r.multiplier, r.flops_threshold, r.status, r.generation) for r in runs] == [
            (0.25, 3_350_000, "queued", 0), (6.0, 80_400_000, "queued", 0)]


def test_create_search_records_precision_and_constraints_and_refuses_unregistered_ones(store):
    import dataclasses

    team, _ = store.create_team("memory")
    request = _request(precision="fp32", constraints=["sram", "latency"])
    new = new_search(team.id, request, BUILTIN["synthetic"], STM32F746G_DISCO, request.resolved_space())
    assert (new.precision, new.constraints) == ("fp32", ("latency", "sram"))
    search_id = create_search(store.session_factory, new)
    with store.session_factory() as session:
        search = session.get_one(Search, search_id)
        assert (search.precision, search.constraints) == ("fp32", ["latency", "sram"])
    for changes, message in [({"precision": "fp16"}, r"precision: must be one of int8, fp32 \(got 'fp16'\)"),
                             ({"constraints": ("flash",)}, "constraints: must include 'latency'"),
                             ({"constraints": ("latency", "ram")}, "constraint: must be one of")]:
        with pytest.raises(ValueError, match=message):
            create_search(store.session_factory, dataclasses.replace(new, **changes))
    with store.session_factory() as session:
        assert session.scalar(select(func.count()).select_from(Search)) == 1


def test_dataset_snapshot_follows_the_catalog(store, tmp_path):
    team, _ = store.create_team("snap")
    request = _request(dataset="mine")
    for options in ({"v": 1}, {"v": 2}):
        spec = DatasetSpec("mine", "folder", tmp_path, options)
        create_search(store.session_factory, new_search(team.id, request, spec, STM32F746G_DISCO,
                                                        request.resolved_space()))
    with store.session_factory() as session:
        row = session.scalars(select(Dataset).where(Dataset.name == "mine")).one()
        assert row.options == {"v": 2} and row.path == str(tmp_path)
        assert session.scalar(select(func.count()).select_from(DeviceProfileRow)) == 1


def test_concurrent_first_submissions_share_one_dataset_row(store, db_url):
    if db_url.startswith("sqlite"):
        pytest.skip("SQLite serialises writers; the race needs concurrent transactions")
    team, _ = store.create_team("racers")
    request = _request(dataset="fresh")
    spec = DatasetSpec("fresh", "synthetic")
    barrier = threading.Barrier(4)
    errors: list[BaseException] = []

    def submit() -> None:
        try:
            barrier.wait()
            create_search(store.session_factory, new_search(team.id, request, spec, STM32F746G_DISCO,
                                                            request.resolved_space()))
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=submit) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    with store.session_factory() as session:
        assert session.scalar(select(func.count()).select_from(Dataset).where(Dataset.name == "fresh")) == 1
        assert session.scalar(select(func.count()).select_from(Search)) == 4
