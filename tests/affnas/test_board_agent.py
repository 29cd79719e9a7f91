"""`affnas board-agent`: a real agent process takes measure jobs from the real board queue.

A search with ``measure_on_board`` is driven to ``succeeded`` through the planner (stand-in
results); its final models' measure jobs are enqueued on Redis, and the console script
``affnas board-agent --burst`` runs a stand-in board command on each file. The command
misbehaves for the fp32 file in each way the contract names (a hang, a crash, garbage), so
every test also shows that a failed measurement loses nothing else: the int8 one succeeds
and the search, runs and final models stay as they were.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from sqlalchemy import select

from core.catalog import BUILTIN
from core.db.models import BoardMeasurement, FinalArtifact, FinalModel, Run, Search
from core.queueing import JobQueue
from core.states import FinalStatus, MeasurementStatus, SearchStatus
from search_space.devices import STM32F746G_DISCO
from server.schemas.searches import SearchRequest
from tests.server.api.helpers import API
from tests.support.planning import SMALL_SEARCH, drive, hashed_result

AFFNAS = Path(sys.executable).with_name("affnas")

BOARD = """\
import json, os, sys, time
path = sys.argv[-1]
mode = sys.argv[1] if not path.endswith("model_int8.tflite") else "good"
print("flashing", os.path.basename(path), "...")  # a flashing tool's chatter before the reading
if mode == "hang":
    print("waiting for the board", file=sys.stderr, flush=True)
    time.sleep(120)
if mode == "crash":
    print("st-flash: no ST-LINK found", file=sys.stderr)
    sys.exit(4)
if mode == "garbage":
    print("latency about 0.4 s")
    sys.exit(0)
size = os.path.getsize(path)
print(json.dumps({"latency_s": 0.25 + size / 1e6, "ram_bytes": 1000 + size, "flash_bytes": size}))
"""


@pytest.fixture
def measured_search(store, settings):
    """A succeeded search with measure_on_board, its measure jobs on the real board queue; (search id, key, jobs)."""
    team, key = store.create_team("board-lab")
    request = SearchRequest(**SMALL_SEARCH, measure_on_board=True)
    search_id = store.create_search(team.id, request, BUILTIN["synthetic"], STM32F746G_DISCO,
                                    request.resolved_space())
    jobs = drive(store.session_factory, search_id, hashed_result)
    queue = JobQueue.from_settings(settings)
    for job in jobs:
        queue.enqueue(job)
    assert queue.queue.count == 0 and queue.measure_queue.count == len(jobs)  # never on the training queue
    return search_id, key, jobs


def _agent(settings, tmp_path: Path, mode: str, timeout_s: float = 20) -> subprocess.CompletedProcess[str]:
    script = tmp_path / "board.py"
    script.write_text(BOARD)
    env = {**os.environ, "AFFNAS_DATABASE_URL": settings.resolved_database_url,
           "AFFNAS_REDIS_URL": str(settings.redis_url), "AFFNAS_DATA_DIR": str(settings.data_dir)}
    command = f"{sys.executable} {script} {mode}"
    return subprocess.run([str(AFFNAS), "board-agent", "--command", command, "--timeout", str(timeout_s), "--burst",
                           "--name", "lab-bench-1"], env=env, capture_output=True, text=True, timeout=180)


def _rows(store, search_id) -> dict[tuple[int, str], BoardMeasurement]:
    with store.session_factory() as session:
        rows = session.scalars(select(BoardMeasurement).where(BoardMeasurement.search_id == search_id)).all()
        return {(m.run_id, m.precision): m for m in rows}


def _file_sizes(store, search_id) -> dict[tuple[int, str], int]:
    with store.session_factory() as session:
        rows = session.execute(
            select(FinalModel.run_id, FinalArtifact.kind, FinalArtifact.size_bytes)
            .join(FinalArtifact, FinalArtifact.final_model_id == FinalModel.id)
            .join(Run, Run.id == FinalModel.run_id).where(Run.search_id == search_id)).all()
    precision = {"tflite": "fp32", "tflite_int8": "int8"}
    return {(run_id, precision[kind]): size for run_id, kind, size in rows if kind in precision}


def _untouched(store, search_id) -> None:
    with store.session_factory() as session:
        assert session.get_one(Search, search_id).status == SearchStatus.SUCCEEDED
        finals = session.scalars(select(FinalModel.status).join(Run, Run.id == FinalModel.run_id)
                                 .where(Run.search_id == search_id)).all()
        assert finals and set(finals) == {FinalStatus.SUCCEEDED}


def test_every_final_model_file_is_measured_and_served(store, settings, tmp_path, measured_search, api_client):
    search_id, key, jobs = measured_search
    assert len(jobs) == 4  # two runs × (fp32, int8)
    proc = _agent(settings, tmp_path, "good")
    assert proc.returncode == 0, proc.stderr
    rows, sizes = _rows(store, search_id), _file_sizes(store, search_id)
    assert set(rows) == set(sizes) and len(rows) == 4
    for which, row in rows.items():
        assert row.status == MeasurementStatus.SUCCEEDED and row.error is None and row.agent == "lab-bench-1"
        assert row.flash_bytes == sizes[which]  # the command got that very file
        assert row.ram_bytes == 1000 + row.flash_bytes and row.latency_s == pytest.approx(0.25 + sizes[which] / 1e6)
    _untouched(store, search_id)

    auth = {"Authorization": f"Bearer {key}"}
    listed = api_client.get(f"{API}/searches/{search_id}/measurements", headers=auth).json()
    assert [(m["run"], m["precision"], m["status"]) for m in listed] == [
        (run, precision, "succeeded") for run, precision in sorted(rows, key=lambda w: rows[w].id)]
    view = api_client.get(f"{API}/searches/{search_id}", headers=auth).json()
    assert view["measure_on_board"] is True
    for run in view["runs"]:
        assert {m["precision"]: m["flash_bytes"] for m in run["final"]["board"]} == {
            "fp32": sizes[(run["id"], "fp32")], "int8": sizes[(run["id"], "int8")]}
    other = store.create_team("another-lab")[1]
    assert api_client.get(f"{API}/searches/{search_id}/measurements",
                          headers={"Authorization": f"Bearer {other}"}).status_code == 404


def test_measurements_recalibrate_a_profile(store, settings, tmp_path, measured_search, api_client):
    search_id, key, _ = measured_search
    assert _agent(settings, tmp_path, "good").returncode == 0
    auth = {"Authorization": f"Bearer {key}"}
    points = [(m.flops, m.latency_s) for m in _rows(store, search_id).values() if m.precision == "int8"]
    response = api_client.post(f"{API}/searches/{search_id}/calibrate", headers=auth,
                               json={"name": "my-board", "precision": "int8"})
    if len({f for f, _ in points}) < 2:  # both runs ended on networks of the same Flops: nothing to fit
        assert response.status_code == 422 and "of different Flops" in response.text
        return
    assert response.status_code == 201, response.text
    profile = response.json()
    assert profile["name"] == "my-board" and profile["sram_bytes"] == STM32F746G_DISCO.sram_bytes
    assert sorted((m["flops"], m["latency_s"]) for m in profile["calibration"]["measurements"]) == sorted(points)
    assert api_client.post(f"{API}/searches/{search_id}/calibrate", headers=auth,
                           json={"name": "my-board"}).status_code == 409
    assert api_client.post(f"{API}/searches/{search_id}/calibrate", headers=auth,
                           json={"name": "other", "precision": "fp16"}).status_code == 422


@pytest.mark.parametrize(("mode", "error", "stderr"), [
    ("hang", "the board command did not finish within 2 s and was stopped", "waiting for the board"),
    ("crash", "the board command exited with status 4", "no ST-LINK found"),
    ("garbage", "the board command its last output line is not JSON", ""),
])
def test_a_bad_command_is_a_failed_measurement_and_nothing_else(store, settings, tmp_path, measured_search, mode,
                                                                  error, stderr):
    search_id, _, _ = measured_search
    proc = _agent(settings, tmp_path, mode, timeout_s=2)
    assert proc.returncode == 0, proc.stderr  # the agent goes on after a failed measurement
    for (_run, precision), row in _rows(store, search_id).items():
        if precision == "fp32":
            assert row.status == MeasurementStatus.FAILED and row.error.startswith(error)
            assert stderr in (row.stderr or "")
            assert row.latency_s is None and row.ram_bytes is None
        else:
            assert row.status == MeasurementStatus.SUCCEEDED, row.error
    _untouched(store, search_id)


def test_a_measurement_is_taken_once(store, settings, tmp_path, measured_search):
    """A second agent on the same queue (the job enqueued twice) claims nothing and changes nothing."""
    search_id, _, jobs = measured_search
    assert _agent(settings, tmp_path, "good").returncode == 0
    before = {w: (r.finished_at, r.latency_s) for w, r in _rows(store, search_id).items()}
    queue = JobQueue.from_settings(settings)
    for job in jobs:
        queue.enqueue(job)
    assert _agent(settings, tmp_path, "crash").returncode == 0
    assert {w: (r.finished_at, r.latency_s) for w, r in _rows(store, search_id).items()} == before


def test_board_agent_refuses_a_bad_command_line(settings):
    env = {**os.environ, "AFFNAS_DATABASE_URL": settings.resolved_database_url}
    proc = subprocess.run([str(AFFNAS), "board-agent", "--command", "python3 'unbalanced"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--command: No closing quotation" in proc.stderr
    proc = subprocess.run([str(AFFNAS), "board-agent", "--command", "true", "--timeout", "0"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "--timeout" in proc.stderr


@pytest.mark.slow
def test_the_tflm_host_interpreter_as_the_board(store, settings, tmp_path):
    """`affnas tflm-measure` as the team's command: real .tflite files measured in TFLM through the real queue."""
    import numpy as np

    from core.results import FinalTrainingResult
    from search_space.build import build_model
    from search_space.genome import Genome
    from tests.support.planning import stand_in_final
    from tests.worker.fixtures import TINY_GENOME
    from worker.tflite import export_tflite, run_tflm

    genome = Genome.from_dict(TINY_GENOME)
    rng = np.random.default_rng(0)
    crops = rng.uniform(-1, 1, (8, 3, genome.input_size, genome.input_size)).astype(np.float32)
    models = export_tflite(build_model(genome, channels_last=False).eval(), genome, crops[:2], crops)
    files = {"tflite": models.fp32, "tflite_int8": models.int8}
    final = FinalTrainingResult(metrics={"tflite": {"status": "exported"}},
                                artifacts={**stand_in_final().artifacts, **files})
    team, _ = store.create_team("tflm-lab")
    request = SearchRequest(**{**SMALL_SEARCH, "flops_multipliers": [1.0]}, measure_on_board=True)
    search_id = store.create_search(team.id, request, BUILTIN["synthetic"], STM32F746G_DISCO,
                                    request.resolved_space())
    queue = JobQueue.from_settings(settings)
    for job in drive(store.session_factory, search_id, hashed_result, final=final):
        queue.enqueue(job)
    env = {**os.environ, "AFFNAS_DATABASE_URL": settings.resolved_database_url,
           "AFFNAS_REDIS_URL": str(settings.redis_url), "AFFNAS_DATA_DIR": str(settings.data_dir)}
    proc = subprocess.run([str(AFFNAS), "board-agent", "--command", f"{AFFNAS} tflm-measure", "--burst",
                           "--timeout", "120"], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = _rows(store, search_id)
    assert {precision for _, precision in rows} == {"fp32", "int8"}
    for (_, precision), row in rows.items():
        assert row.status == MeasurementStatus.SUCCEEDED, (row.error, row.stderr)
        content = files["tflite" if precision == "fp32" else "tflite_int8"]
        assert row.flash_bytes == len(content)
        assert row.ram_bytes == run_tflm(content, crops[:1]).arena_bytes  # the arena TFLM allocates
        assert 0 < row.latency_s < 10


def test_tflm_measure_refuses_what_is_not_a_model(tmp_path):
    missing = subprocess.run([str(AFFNAS), "tflm-measure", str(tmp_path / "none.tflite")], capture_output=True,
                             text=True, timeout=120)
    assert missing.returncode == 2 and "no such file" in missing.stderr
    junk = tmp_path / "junk.tflite"
    junk.write_bytes(b"not a flatbuffer")
    proc = subprocess.run([str(AFFNAS), "tflm-measure", str(junk)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "junk.tflite: not a model TensorFlow Lite Micro can run" in proc.stderr


def test_a_measurement_whose_agent_died_is_failed_and_a_lost_job_enqueued_again(store, settings, measured_search):
    """The reconciler's part: a queued measurement whose job Redis lost is enqueued again; one claimed by an
    agent that never finished is failed past the job's timeout, with the agent named."""
    from datetime import timedelta

    from core.db.types import utcnow
    from core.orchestrator import build_orchestrator
    from core.reconciler import Reconciler

    search_id, _, jobs = measured_search
    orchestrator = build_orchestrator(settings)
    queue = orchestrator.queue
    queue.withdraw([jobs[0].job_id])  # Redis lost it
    assert orchestrator.claim_measurement(jobs[1], "agent-that-dies") is not None  # claimed, never finished
    with store.session_factory.begin() as session:
        claimed = session.get_one(BoardMeasurement, jobs[1].target_id)
        claimed.started_at = utcnow() - timedelta(hours=4)
        lost = session.get_one(BoardMeasurement, jobs[0].target_id)
        lost.created_at = utcnow() - timedelta(minutes=5)
    report = Reconciler(orchestrator, settings.stale_after_s).run_once()
    assert jobs[0].job_id in report.reenqueued and report.abandoned == [jobs[1].target_id]
    assert jobs[0].job_id in queue.measure_queue.get_job_ids()
    rows = {m.id: m for m in _rows(store, search_id).values()}
    assert rows[jobs[1].target_id].status == MeasurementStatus.FAILED
    assert "board agent agent-that-dies took it and never recorded a result" in rows[jobs[1].target_id].error
    _untouched(store, search_id)
