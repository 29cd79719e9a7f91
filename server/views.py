"""Rows → frozen API models. Only the store calls these; routes never see ORM rows."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, cast

from sqlalchemy import Row

from core.artifacts import TFLITE_ARTIFACTS, Precision
from core.db.models import BoardMeasurement, Candidate, DeviceProfileRow, FinalModel, Run, Search, val_accuracy_of
from core.planner.objectives import contenders, objective_of
from core.planner.rungs import rungs_of
from core.predictor import describe
from core.recipe import Recipe
from core.results import EpochRecord
from core.states import FinalStatus, TFLiteStatus
from search_space.deployment import contradictions, fits_device, predicted_at
from search_space.devices import DeviceProfile
from search_space.genome import Genome
from search_space.pareto import Objectives, ObjectiveSpace, non_dominated
from search_space.resolve import resolve
from server.concepts import reported_parameters
from server.schemas.candidates import CandidateDetail, CandidateOut, Inherited, JudgedBy, NetworkOut, ResolvedBlockOut
from server.schemas.common import Progress
from server.schemas.devices import DeviceOut
from server.schemas.front import FRONT_OBJECTIVES, FrontMember, FrontOut, HypervolumeAt, ObjectivePoint
from server.schemas.measurements import BoardMeasurementOut
from server.schemas.runs import (
    Artifacts,
    Contradiction,
    Deliverable,
    FinalFits,
    FinalOut,
    GenerationPredictorOut,
    Measured,
    MeasuredFigures,
    PredictedFigures,
    RunOut,
)
from server.schemas.searches import SearchProgress, SearchSummary, TrainingBudget
from server.urls import ARTIFACT_FILES, artifact_url, final_artifact_url

CandidateLike = Candidate | Row[Any]


def progress(epoch: int | None, loss: float | None) -> Progress | None:
    return None if epoch is None else Progress(epoch=epoch, loss=loss)


def judged_by(row: CandidateLike, device_names: Mapping[int, str]) -> JudgedBy | None:
    """The profile (named by ``device_names``, profile id → name) and threshold a candidate row was judged by."""
    name = device_names.get(row.device_profile_id) if row.device_profile_id is not None else None
    if name is None or row.flops_threshold is None:
        return None
    return JudgedBy.model_construct(device=name, flops_threshold=row.flops_threshold)


def candidate_out(row: CandidateLike, device_names: Mapping[int, str]) -> CandidateOut:
    """The API view of a candidate row (an ORM object or a Core row of the candidates table).

    ``device_names`` names the device profiles by id, for :func:`judged_by`.

    Built without validating it again: every value comes from a typed column the planner
    wrote, and a page of 500 candidates would spend milliseconds checking them.
    """
    return CandidateOut.model_construct(
        id=row.id, run=row.run_id, generation=row.generation, slot=row.slot, genome=row.genome,
        canonical=row.canonical, hash=row.hash, status=row.status,
        mutation=row.mutation, flops=row.flops, params=row.params, predicted_latency_s=row.predicted_latency_s,
        flash_bytes=row.flash_bytes, peak_ram_bytes=row.peak_ram_bytes,
        predicted_arena_bytes=row.predicted_arena_bytes, predicted_tflite_bytes=row.predicted_tflite_bytes,
        fits_device=row.fits_device,
        judged_by=judged_by(row, device_names), rejection_reason=row.rejection_reason,
        val_accuracy=val_accuracy_of(row), val_miou=row.val_miou,
        val_loss=row.val_loss, penalty=row.penalty, epochs_run=row.epochs_run, train_seconds=row.train_seconds,
        rung=row.rung, epochs_target=row.epochs_target, fully_trained=row.fully_trained,
        predicted_accuracy=row.predicted_accuracy, proxies=row.proxies, pruned=row.prune_reason is not None,
        prune_reason=row.prune_reason, simulated=row.simulated,
        inherited=Inherited.model_construct(**row.inherited) if row.inherited else None,
        worker=row.worker, progress=progress(row.progress_epoch, row.progress_loss), cached_from=row.cached_from_id,
        error=row.error, created_at=row.created_at, started_at=row.started_at, finished_at=row.finished_at,
        heartbeat_at=row.heartbeat_at,
    )


FileLink = Callable[[str], str]
"""The link to one file (its kind) of a final model."""


def file_link(search_id: int, row: FinalModel, by_final: bool) -> FileLink:
    """Where a final model's files are linked: under its run (``by_final`` false: a threshold run's one final
    model, as it always was), or under its own id (a pareto run's several)."""
    if by_final:
        return lambda kind: final_artifact_url(search_id, row.id, kind)
    return lambda kind: artifact_url(search_id, row.run_id, kind)


def artifact_urls(link: FileLink, kinds: set[str] | None = None) -> Artifacts:
    """Links to the final model's files: every required one, and the optional ones in ``kinds``."""
    return Artifacts(**{kind: link(kind) for kind, file in ARTIFACT_FILES.items()
                        if file.required or (kinds is not None and kind in kinds)})


def board_measurement_out(row: BoardMeasurement) -> BoardMeasurementOut:
    return BoardMeasurementOut(
        id=row.id, run=row.run_id, precision=cast(Precision, row.precision),
        flops=row.flops, status=row.status, agent=row.agent,
        latency_s=row.latency_s, ram_bytes=row.ram_bytes, flash_bytes=row.flash_bytes, error=row.error,
        stderr=row.stderr, created_at=row.created_at, started_at=row.started_at, finished_at=row.finished_at,
    )


def deliverable_out(link: FileLink, precision: str, device: DeviceProfile, candidate: Candidate,
                    measured: Measured | None) -> Deliverable:
    """The file at the search's ``precision``: its fit on ``measured`` (TFLM's figures, ``None``: not measured) and
    where they contradict what the search predicted for ``candidate`` (its row's figures, else worked out)."""
    predicted = predicted_at(Genome.from_dict(candidate.genome), precision, candidate.predicted_arena_bytes,
                             candidate.predicted_tflite_bytes)
    kind = TFLITE_ARTIFACTS[precision]
    unmeasured = Deliverable(precision=precision, artifact=kind, url=None, fits_device=None, arena_bytes=None,
                             flash_bytes=None, predicted_arena_bytes=predicted.arena_bytes,
                             predicted_tflite_bytes=predicted.tflite_bytes, contradictions=[])
    if measured is None:
        return unmeasured
    figures: MeasuredFigures = getattr(measured, precision)
    found = contradictions(precision, figures.arena_bytes, figures.flash_bytes, predicted.arena_bytes,
                           predicted.tflite_bytes, device)
    return unmeasured.model_copy(update={
        "url": link(kind), "arena_bytes": figures.arena_bytes,
        "flash_bytes": figures.flash_bytes,
        "fits_device": fits_device(figures.arena_bytes, figures.flash_bytes, device),
        "contradictions": [Contradiction(constraint=c.constraint, measured_bytes=c.measured_bytes,
                                         predicted_bytes=c.predicted_bytes, limit_bytes=c.limit_bytes,
                                         message=c.message) for c in found],
    })


def final_out(row: FinalModel, search_id: int, device: DeviceProfileRow, precision: str, candidate: Candidate,
              board: Sequence[BoardMeasurement] = (), by_final: bool = False) -> FinalOut:
    """The API view of a final model of ``candidate`` in a search shipping ``precision``; its TFLite figures from
    its metrics (``metrics["tflite"]``); its files linked by its own id when ``by_final`` (:func:`file_link`)."""
    link = file_link(search_id, row, by_final)
    done = row.status == FinalStatus.SUCCEEDED
    tflite: dict[str, Any] = (row.metrics or {}).get("tflite") or {} if done else {}
    exported = tflite.get("status") == TFLiteStatus.EXPORTED
    measured = Measured.model_validate(tflite["measured"]) if exported else None
    profile = device.profile()
    return FinalOut(
        id=row.id,
        status=row.status,
        candidate=row.candidate_id,
        metrics=row.metrics if done else None,
        artifacts=artifact_urls(link, set(TFLITE_ARTIFACTS.values()) if exported else None) if done else None,
        tflite_status=TFLiteStatus(tflite["status"]) if tflite.get("status") else None,
        tflite_error=tflite.get("error") or tflite.get("reason"),
        measured=measured,
        predicted=PredictedFigures.model_validate(tflite["predicted"]) if exported else None,
        fits_device=FinalFits(**{p: fits_device(getattr(measured, p).arena_bytes, getattr(measured, p).flash_bytes,
                                                profile) for p in TFLITE_ARTIFACTS}) if measured is not None else None,
        deliverable=deliverable_out(link, precision, profile, candidate, measured),
        board=[board_measurement_out(b) for b in board],
        progress=progress(row.progress_epoch, row.progress_loss) if row.status == FinalStatus.RUNNING else None,
        error=row.error,
        finished_at=row.finished_at,
    )


def run_out(
    row: Run,
    device: DeviceProfileRow,
    best: Candidate | None,
    counts: dict[str, int],
    finals: Sequence[FinalOut],
    device_names: Mapping[int, str],
    predictor: Sequence[tuple[int, dict[str, Any]]] = (),
) -> RunOut:
    """A run; ``finals`` its final models, the best-ranked first (its ``final``); ``predictor`` its generations'
    predictor records by index, the first first."""
    return RunOut(
        id=row.id, multiplier=row.multiplier, flops_threshold=row.flops_threshold,
        predicted_latency_budget_s=device.profile().predicted_latency_s(row.flops_threshold), status=row.status,
        generation=row.generation, best=candidate_out(best, device_names) if best is not None else None,
        candidate_counts=counts, final=finals[0] if finals else None, finals=list(finals),
        started_from=row.started_from,
        predictor=[generation_predictor_out(index, record) for index, record in predictor],
        error=row.error, created_at=row.created_at, started_at=row.started_at, finished_at=row.finished_at,
    )


def generation_predictor_out(index: int, record: dict[str, Any]) -> GenerationPredictorOut:
    """Generation ``index``'s predictor record (:mod:`core.predictor.record`), with its summary."""
    return GenerationPredictorOut(
        generation=index, model=record.get("model"), fitted_on=int(record.get("fitted_on") or 0),
        ranked_by=record.get("ranked_by"), proposed=int(record.get("proposed") or 0),
        trained=int(record.get("trained") or 0), explored=int(record.get("explored") or 0),
        fallback=record.get("fallback"), summary=describe(record))


def search_summary(row: Search, dataset_name: str, device_name: str, progress: SearchProgress,
                   budget: TrainingBudget) -> SearchSummary:
    recipe = Recipe.model_validate(row.recipe)
    return SearchSummary(
        id=row.id, status=row.status,
        status_reason=row.status_reason, dataset=dataset_name, dataset_snapshot=row.dataset_snapshot,
        measure_on_board=row.measure_on_board, precision=row.precision, constraints=list(row.constraints),
        predictor=row.predictor, start=row.start, warm_start=row.warm_start, prune=row.prune, simulated=row.simulated,
        objective=row.objective, strategy=row.strategy, mutation=row.mutation_reach, fidelity=row.fidelity,
        **reported_parameters(row.strategy_params), rung_epochs=list(rungs_of(row)), inherit=row.inherit,
        budget=budget,
        device=device_name,
        flops_multipliers=list(row.flops_multipliers), base_flops=row.base_flops, generations=row.generations,
        children=row.children, epochs=row.epochs, seed=row.seed, batch_size=recipe.batch_size, lr=recipe.lr,
        patience=recipe.patience, penalty=recipe.penalty, recipe=recipe, search_space=row.search_space,
        progress=progress, created_at=row.created_at, started_at=row.started_at, finished_at=row.finished_at,
    )


def network_out(genome: Genome) -> NetworkOut:
    """The network ``genome`` builds, as :func:`search_space.resolve.resolve` decides its shapes."""
    net = resolve(genome)
    blocks = [ResolvedBlockOut(index=b.index, in_channels=b.in_channels, expand_filters=b.expand_filters,
                               out_channels=b.out_channels, kernel_size=b.kernel_size, stride=b.stride,
                               activation=b.activation, in_size=b.in_size, out_size=b.out_size, residual=b.residual)
              for b in net.blocks]
    return NetworkOut(input_size=net.input_size, head_filters=net.head_filters, low_tap=net.low_tap,
                      high_tap=len(net.blocks) - 1, mask_size=net.mask_size, blocks=blocks)


def device_out(row: DeviceProfileRow) -> DeviceOut:
    return DeviceOut(name=row.name, seconds_per_mflop=row.seconds_per_mflop, intercept_s=row.intercept_s,
                     sram_bytes=row.sram_bytes, flash_bytes=row.flash_bytes)


def candidate_detail(
    row: Candidate, parent: Candidate | None, start: Genome, device: DeviceProfileRow, device_names: Mapping[int, str]
) -> CandidateDetail:
    """A candidate's page: its row, its parent (``None``: a child of the search's ``start`` genome), its network."""
    genome = Genome.from_dict(row.genome)
    parent_genome = Genome.from_dict(parent.genome) if parent is not None else start
    base = candidate_out(row, device_names)
    return CandidateDetail(
        **{name: getattr(base, name) for name in CandidateOut.model_fields},
        parent=parent.id if parent is not None else None,
        parent_canonical=parent_genome.canonical(),
        history=[EpochRecord.model_validate(record) for record in row.history or []],
        network=network_out(genome), device=device_out(device),
    )


def objective_point(objectives: Objectives) -> ObjectivePoint:
    return ObjectivePoint(validation_error=objectives.error, predicted_latency_s=objectives.predicted_latency_s,
                          predicted_arena_bytes=objectives.predicted_arena_bytes)


def front_out(search: Search, run: Run, device: DeviceProfileRow, trained: Sequence[Candidate],
              finals: Mapping[int, FinalOut], device_names: Mapping[int, str]) -> FrontOut:
    """The front of a pareto search's ``run``: of its fully ``trained`` candidates, the non-dominated ones (each with
    its position in the run's selection order and its final model, by candidate id in ``finals``), and the
    hypervolume of all of them by generation in the run's objective space."""
    profile = device.profile()
    space = ObjectiveSpace.for_run(profile, run.flops_threshold)
    ranked_by = contenders(trained, profile, search.precision)
    position = {candidate_id: i for i, candidate_id in enumerate(objective_of(search).ranked(ranked_by))}
    points = [c.objectives.point for c in ranked_by]
    members = [(trained[i], ranked_by[i]) for i in non_dominated(points)]
    members.sort(key=lambda m: (m[1].objectives.predicted_latency_s, position[m[0].id]))
    return FrontOut(
        search_id=search.id, objectives=list(FRONT_OBJECTIVES), reference_point=objective_point(space.reference),
        ideal_point=objective_point(space.ideal),
        members=[FrontMember.model_construct(**dict(candidate_out(row, device_names)), rank_position=position[row.id],
                                             final=finals.get(row.id)) for row, _ in members],
        hypervolume=[HypervolumeAt(generation=g, hypervolume=v) for g, v in space.hypervolume_by_generation(
            (row.generation, c.objectives) for row, c in zip(trained, ranked_by, strict=True))],
    )
