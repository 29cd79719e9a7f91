"""GET /metrics: the API's Prometheus metrics, read from SQL and Redis at scrape time, and request latency."""

from __future__ import annotations

from collections.abc import Iterator
from enum import StrEnum

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from prometheus_client.metrics_core import Metric
from prometheus_client.parser import text_string_to_metric_families
from sqlalchemy import func, select

from core import planner
from core.db.models import Base, Candidate, FinalModel, Search
from core.jobs import Job, JobKind
from core.orchestrator import in_transaction
from core.queueing import JobQueue, get_queue
from core.results import Failure
from core.settings import Settings
from core.states import CandidateStatus, FinalStatus, SearchStatus
from server.main import create_app
from server.metrics import install_metrics
from server.store import Store
from tests.server.api.helpers import API
from tests.support.doubles import RecordingOrchestrator
from tests.support.planning import claim, drive, hashed_result, make_search, run_child

STATE_GAUGES: dict[str, tuple[type[Base], type[StrEnum]]] = {
    "affnas_candidates": (Candidate, CandidateStatus),
    "affnas_searches": (Search, SearchStatus),
    "affnas_final_trainings": (FinalModel, FinalStatus),
}
DOWN_REDIS = "redis://127.0.0.1:1/0"
DOWN_DATABASE = "postgresql+psycopg://postgres@127.0.0.1:1/none"


def metrics_app(settings: Settings, store: Store) -> FastAPI:
    app = create_app(settings, orchestrator=RecordingOrchestrator(store), reconcile=False)
    install_metrics(app)
    return app


@pytest.fixture
def client(settings: Settings, store: Store) -> Iterator[TestClient]:
    with TestClient(metrics_app(settings, store)) as client:
        yield client


def scrape(client: TestClient) -> dict[str, Metric]:
    response = client.get("/metrics")
    assert response.status_code == 200, response.text
    return {family.name: family for family in text_string_to_metric_families(response.text)}


def by_status(family: Metric) -> dict[str, float]:
    return {sample.labels["status"]: sample.value for sample in family.samples}


def sql_by_status(store: Store, model: type[Base], enum: type[StrEnum]) -> dict[str, float]:
    """Rows of ``model`` per status, as SQL counts them, every value of ``enum`` included."""
    column = model.status  # type: ignore[attr-defined]
    with store.session_factory() as session:
        counted: dict[str, int] = dict(session.execute(select(column, func.count()).group_by(column)).all())
    return {status.value: float(counted.get(status, 0)) for status in enum}


def request_counts(families: dict[str, Metric]) -> dict[tuple[str, str, str], float]:
    """``(method, route, status)`` → requests observed, from the latency histogram's ``_count`` samples."""
    family = families["affnas_http_request_duration_seconds"]
    return {(s.labels["method"], s.labels["route"], s.labels["status"]): s.value
            for s in family.samples if s.name == "affnas_http_request_duration_seconds_count"}


# -- the endpoint -------------------------------------------------------------------------------
def test_metrics_are_prometheus_text_without_a_key(client):
    response = client.get("/metrics")  # no Authorization header
    assert response.status_code == 200
    assert response.headers["content-type"] == "text/plain; version=0.0.4; charset=utf-8"
    families = {f.name: f for f in text_string_to_metric_families(response.text)}
    assert {name: f.type for name, f in families.items()} == {
        "affnas_queue_jobs": "gauge", "affnas_candidates": "gauge", "affnas_searches": "gauge",
        "affnas_final_trainings": "gauge", "affnas_training_seconds": "gauge",
        "affnas_http_request_duration_seconds": "histogram",
    }
    units = {name: f.documentation.rsplit("(", 1)[-1] for name, f in families.items()}
    assert units == {"affnas_queue_jobs": "jobs)", "affnas_candidates": "rows)", "affnas_searches": "rows)",
                     "affnas_final_trainings": "rows)", "affnas_training_seconds": "seconds)",
                     "affnas_http_request_duration_seconds": "seconds)"}
    assert "/metrics" not in client.get("/openapi.json").json()["paths"]
    openmetrics = client.get("/metrics", headers={"Accept": "application/openmetrics-text; version=1.0.0"})
    assert openmetrics.headers["content-type"].startswith("application/openmetrics-text; version=1.0.0")
    assert openmetrics.text.endswith("# EOF\n")


def test_installing_twice_changes_nothing(settings, store):
    app = metrics_app(settings, store)
    registry = app.state.metrics_registry
    install_metrics(app)
    assert app.state.metrics_registry is registry
    with TestClient(app) as client:
        client.get(f"{API}/health")
        assert request_counts(scrape(client)) == {("GET", f"{API}/health", "200"): 1.0}  # timed once, not twice


def test_apps_in_one_process_keep_their_own_metrics(settings, store):
    with TestClient(metrics_app(settings, store)) as first, TestClient(metrics_app(settings, store)) as second:
        first.get(f"{API}/health")
        assert request_counts(scrape(first)) == {("GET", f"{API}/health", "200"): 1.0}
        assert request_counts(scrape(second)) == {}


# -- the state, from SQL and Redis -----------------------------------------------------------------
def test_state_gauges_are_what_sql_says_at_scrape_time(client, store):
    before = scrape(client)
    for name, (_, enum) in STATE_GAUGES.items():
        assert by_status(before[name]) == {status.value: 0.0 for status in enum}
    assert before["affnas_training_seconds"].samples[0].value == 0.0

    factory = store.session_factory
    drive(factory, make_search(store), hashed_result)  # succeeded: trained children, final trainings
    drive(factory, make_search(store), hashed_result)  # the same genomes again: cached children (with seconds)
    make_search(store)  # queued, never started
    cancelled = make_search(store)
    in_transaction(factory, lambda s: planner.cancel_search(s, cancelled))
    running = make_search(store, seed=99)  # another seed: children of their own, not cached from the first
    jobs = in_transaction(factory, lambda s: planner.start_search(s, running))
    assert claim(factory, jobs[0])  # one child running, one failed, the others queued
    run_child(factory, jobs[1], Failure("stand-in failure"))

    after = scrape(client)
    for name, (model, enum) in STATE_GAUGES.items():
        expected = sql_by_status(store, model, enum)
        assert by_status(after[name]) == expected, name
    assert {k for k, v in by_status(after["affnas_candidates"]).items() if v} >= {  # the comparison is not 0 == 0
        CandidateStatus.SUCCEEDED, CandidateStatus.CACHED, CandidateStatus.RUNNING, CandidateStatus.FAILED,
        CandidateStatus.QUEUED}
    assert {k for k, v in by_status(after["affnas_searches"]).items() if v} == {
        SearchStatus.SUCCEEDED, SearchStatus.QUEUED, SearchStatus.CANCELLED, SearchStatus.RUNNING}
    assert by_status(after["affnas_final_trainings"])[FinalStatus.SUCCEEDED] > 0

    with factory() as session:
        seconds = session.scalar(select(func.sum(Candidate.train_seconds))
                                 .where(Candidate.status == CandidateStatus.SUCCEEDED))
        every_seconds = session.scalar(select(func.sum(Candidate.train_seconds)))
    assert seconds and every_seconds and every_seconds > seconds > 0  # cached children's seconds are not counted
    assert after["affnas_training_seconds"].samples[0].value == pytest.approx(seconds)


def test_queue_jobs_is_the_length_of_the_rq_queue(client, settings):
    assert scrape(client)["affnas_queue_jobs"].samples[0].value == 0
    queue = get_queue(settings)
    for candidate_id in (1, 2):
        JobQueue(queue).enqueue(Job(JobKind.TRAIN, candidate_id, f"affnas-cand-{candidate_id}-a0"))
    assert len(queue) == 2
    assert scrape(client)["affnas_queue_jobs"].samples[0].value == 2


def test_the_queue_length_is_left_out_while_redis_is_down(settings, store):
    down = settings.model_copy(update={"redis_url": DOWN_REDIS})
    with TestClient(metrics_app(down, store)) as client:
        families = scrape(client)
    assert "affnas_queue_jobs" not in families
    assert set(STATE_GAUGES) | {"affnas_training_seconds"} <= set(families)


def test_the_database_counts_are_left_out_while_the_database_is_down(settings, store, team_key):
    down = settings.model_copy(update={"database_url": DOWN_DATABASE})
    with TestClient(metrics_app(down, store), raise_server_exceptions=False) as client:
        answered = client.get(f"{API}/searches", headers={"Authorization": f"Bearer {team_key}"})
        families = scrape(client)
    assert answered.status_code == 503
    # (prometheus_client also writes each histogram's creation time, as the gauge ``<name>_created``)
    assert set(families) == {"affnas_queue_jobs", "affnas_http_request_duration_seconds",
                             "affnas_http_request_duration_seconds_created"}
    assert request_counts(families) == {("GET", f"{API}/searches", "503"): 1.0}  # the outage's answer, not a 500


# -- request latency ------------------------------------------------------------------------------
def test_latency_is_labelled_by_route_template_never_by_path(client, auth):
    assert client.get(f"{API}/searches", headers=auth).status_code == 200
    for search_id in (1, 2):
        assert client.get(f"{API}/searches/{search_id}", headers=auth).status_code == 404
    assert client.get(f"{API}/searches/3").status_code == 401
    assert client.delete(f"{API}/searches", headers=auth).status_code == 405
    assert client.get("/no/such/path").status_code == 404
    assert client.request("BREW", f"{API}/health").status_code == 405
    client.get("/metrics")

    families = scrape(client)
    assert request_counts(families) == {
        ("GET", f"{API}/searches", "200"): 1.0,
        ("GET", f"{API}/searches/{{search_id}}", "404"): 2.0,
        ("GET", f"{API}/searches/{{search_id}}", "401"): 1.0,
        ("DELETE", f"{API}/searches", "405"): 1.0,
        ("GET", "unmatched", "404"): 1.0,
        ("other", f"{API}/health", "405"): 1.0,
    }
    samples = families["affnas_http_request_duration_seconds"].samples
    total = [s for s in samples if s.name.endswith("_sum") and s.labels["route"] == f"{API}/searches"]
    assert total and total[0].value > 0
    buckets = [s for s in samples if s.name.endswith("_bucket") and s.labels["route"] == f"{API}/searches"]
    assert {s.labels["le"] for s in buckets} >= {"0.1", "1.0", "+Inf"}
