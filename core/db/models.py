"""The SQL schema (SQLAlchemy 2.x typed ORM): the single source of truth of every search.

Tables: ``teams``, ``api_keys`` and ``worker_tokens`` (only a sha256 of each key or token is
stored), ``datasets`` (snapshots of the catalog entries a search named), ``device_profiles`` (snapshots of the
built-in boards, and each team's own profiles), ``searches``,
``runs`` (one per Flops multiplier), ``generations``, ``candidates`` (every child ever
proposed, trained, cached or rejected), ``candidate_checkpoints`` (a halving or inheriting
child's training state) and ``final_models`` (one per run under objective threshold, up to ``final_front`` under
pareto; one per candidate of a run), ``final_artifacts`` and ``board_measurements``.

Statuses are short strings checked by a constraint built from the enums of
:mod:`core.states`, and read back as members of those enums; a search's objective, strategy, mutation
reach, fidelity and precision are names of the registries of :mod:`search_space.registry`, their form
checked by a constraint (:mod:`core.db.base`). The declarative base is :mod:`core.db.base`;
the teams', keys', datasets' and device profiles' tables are :mod:`core.db.catalog`, the final models'
tables :mod:`core.db.finals`. Every timestamp is
timezone-aware UTC. ``runs``, ``generations`` and ``candidates`` reference each other (a
run's parent and best candidate, a generation's parent and selected child); those
foreign keys are created after the tables (``use_alter``) so both PostgreSQL and SQLite
can build the cycle.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    BigInteger,
    Boolean,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
    false,
    text,
    true,
)
from sqlalchemy.orm import Mapped, mapped_column

from core.db.base import ID_MAX, NAMING_CONVENTION, Base, name_check, status_check
from core.db.catalog import ApiKey, Dataset, DeviceProfileRow, Team, WorkerToken
from core.db.finals import BoardMeasurement, FinalArtifact, FinalModel
from core.db.types import StatusType, utcnow
from core.results import EvaluationResult, ValAccuracy
from core.states import CandidateStatus, GenerationStatus, RunStatus, SearchStatus
from search_space.constraints import DEFAULT_CONSTRAINTS
from search_space.fidelity import FIDELITIES
from search_space.objectives import OBJECTIVES
from search_space.precisions import PRECISIONS
from search_space.reaches import REACHES
from search_space.registry import MAX_NAME_LENGTH
from search_space.starts import STARTS
from search_space.strategies import STRATEGIES


class Search(Base):
    """One submitted search with every parameter it was submitted with."""

    __tablename__ = "searches"
    __table_args__ = (
        status_check(SearchStatus),
        name_check("strategy"),
        name_check("mutation_reach"),
        name_check("fidelity"),
        name_check("precision"),
        name_check("objective"),
        name_check("start"),
        Index(None, "team_id", "created_at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id"))
    dataset_id: Mapped[int] = mapped_column(ForeignKey("datasets.id"))
    device_id: Mapped[int] = mapped_column(ForeignKey("device_profiles.id"))
    status: Mapped[SearchStatus] = mapped_column(StatusType(SearchStatus), default=SearchStatus.QUEUED, index=True)
    status_reason: Mapped[str | None] = mapped_column(Text, default=None)
    base_flops: Mapped[int] = mapped_column(BigInteger)
    flops_multipliers: Mapped[list[Any]] = mapped_column()
    generations: Mapped[int] = mapped_column(Integer)
    children: Mapped[int] = mapped_column(Integer)
    epochs: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(BigInteger)
    recipe: Mapped[dict[str, Any]] = mapped_column()
    search_space: Mapped[dict[str, Any]] = mapped_column()
    request: Mapped[dict[str, Any]] = mapped_column()
    dataset_snapshot: Mapped[str | None] = mapped_column(String(64), default=None)
    """The dataset's fingerprint at submission (:mod:`core.datasets.snapshot`); every worker checks its copy
    against it before it trains. NULL: not recorded (a search older than migration 0006, or the API could not
    list the dataset's files), so not checked."""
    objective: Mapped[str] = mapped_column(String(MAX_NAME_LENGTH), default=OBJECTIVES.default,
                                           server_default=OBJECTIVES.default)
    """What it optimises, and so how its runs are laid out, ranked and finally trained: a name of
    :data:`search_space.objectives.OBJECTIVES` (a search older than migration 0012: ``threshold``)."""
    strategy: Mapped[str] = mapped_column(String(MAX_NAME_LENGTH), default=STRATEGIES.default,
                                          server_default=STRATEGIES.default)
    """How a run proposes children: a name of :data:`search_space.strategies.STRATEGIES`, or the objective's own
    (``nsga2`` of ``pareto``; :data:`search_space.concepts.ALL_STRATEGIES`) (its form checked here)."""
    mutation_reach: Mapped[str] = mapped_column(String(MAX_NAME_LENGTH), default=REACHES.default,
                                                server_default=REACHES.default)
    """How far a mutation moves: a name of :data:`search_space.reaches.REACHES`."""
    fidelity: Mapped[str] = mapped_column(String(MAX_NAME_LENGTH), default=FIDELITIES.default,
                                          server_default=FIDELITIES.default)
    """How long children train: a name of :data:`search_space.fidelity.FIDELITIES`."""
    inherit: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    strategy_params: Mapped[dict[str, Any] | None] = mapped_column(default=None)
    """The strategy's, fidelity's and objective's parameters (aging: ``population``, ``sample_size``; halving:
    ``eta``; pareto: nsga2's ``population`` and ``final_front``); NULL when they have none."""
    measure_on_board: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    """Whether each final model's ``.tflite`` files are measured by a board agent (:class:`BoardMeasurement`)."""
    precision: Mapped[str] = mapped_column(String(MAX_NAME_LENGTH), default=PRECISIONS.default)
    """The format the team ships, which its children's predicted memory is of: a name of
    :data:`search_space.precisions.PRECISIONS` (a search older than migration 0011: ``fp32``)."""
    constraints: Mapped[list[Any]] = mapped_column(default=lambda: list(DEFAULT_CONSTRAINTS))
    """What a child must meet to be trained, in registration order: names of
    :data:`search_space.constraints.CONSTRAINTS` (a search older than migration 0011: ``["latency"]``)."""
    predictor: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    """Whether a performance predictor fitted on the team's trained candidates chooses which proposed children
    train (:attr:`Generation.predictor` says what it did in each generation)."""
    start: Mapped[str] = mapped_column(String(MAX_NAME_LENGTH), default=STARTS.default, server_default=STARTS.default)
    """Where each run starts: a name of :data:`search_space.starts.STARTS` (a search older than migration 0013:
    ``minimal``)."""
    warm_start: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    """Whether each run starts from the team's best trained candidates on the dataset (:attr:`Run.started_from`)."""
    prune: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    """Whether a child whose learning curve cannot reach its generation's best stops early
    (:attr:`Candidate.prune_reason`)."""
    simulated: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    """Whether any of its results was made up by a simulated trainer (:attr:`Candidate.simulated`): then it ends
    without final trainings (:mod:`core.planner.simulated`)."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)


class Run(Base):
    """The search at one Flops multiplier: its threshold, generation reached, parent and best."""

    __tablename__ = "runs"
    __table_args__ = (
        status_check(RunStatus),
        UniqueConstraint("search_id", "multiplier"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    search_id: Mapped[int] = mapped_column(ForeignKey("searches.id", ondelete="CASCADE"), index=True)
    multiplier: Mapped[float] = mapped_column(Float)
    flops_threshold: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[RunStatus] = mapped_column(StatusType(RunStatus), default=RunStatus.QUEUED)
    generation: Mapped[int] = mapped_column(Integer, default=0)
    parent_candidate_id: Mapped[int | None] = mapped_column(
        ForeignKey("candidates.id", use_alter=True, ondelete="SET NULL"), default=None
    )
    best_candidate_id: Mapped[int | None] = mapped_column(
        ForeignKey("candidates.id", use_alter=True, ondelete="SET NULL"), default=None
    )
    error: Mapped[str | None] = mapped_column(Text, default=None)
    started_from: Mapped[list[Any] | None] = mapped_column(default=None)
    """The ids of the candidates (of the team's earlier searches) a ``warm_start`` run started from, best first;
    NULL: it started as its search's ``start`` says."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)


class Generation(Base):
    """One generation of a run (``index`` is 1-based); closed once its child is selected."""

    __tablename__ = "generations"
    __table_args__ = (
        status_check(GenerationStatus),
        UniqueConstraint("run_id", "index"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    parent_candidate_id: Mapped[int | None] = mapped_column(
        ForeignKey("candidates.id", use_alter=True, ondelete="SET NULL"), default=None
    )
    status: Mapped[GenerationStatus] = mapped_column(StatusType(GenerationStatus), default=GenerationStatus.OPEN)
    selected_candidate_id: Mapped[int | None] = mapped_column(
        ForeignKey("candidates.id", use_alter=True, ondelete="SET NULL"), default=None
    )
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    rung: Mapped[int] = mapped_column(Integer, default=0, server_default=text("0"))
    """The rung of successive halving its children are at (0 under full fidelity)."""
    predictor: Mapped[dict[str, Any] | None] = mapped_column(default=None)
    """What the performance predictor did when the generation was proposed (a ``predictor`` search): what it was
    fitted on and how many proposals it ranked, or why it could not fit and the strategy's own proposals were
    trained instead; NULL: no predictor."""
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    closed_at: Mapped[datetime | None] = mapped_column(default=None)


SUMMARY_INDEX_INCLUDES = ("slot", "images_trained", "train_seconds")
"""The columns the ``(search_id, run_id, status)`` index of candidates carries besides its keys (PostgreSQL)."""
COLUMNS_INDEX_INCLUDES = ("run_id", "generation", "status", "predicted_latency_s", "val_acc_mean")
"""The columns the ``(search_id, id)`` index of candidates carries besides its keys (PostgreSQL)."""


class Candidate(Base):
    """One child: its genome and cost, and (once trained or cached) its validation result.

    ``slot`` is the child slot 0..children-1 of its generation (NULL for rejected rows,
    which never occupy a slot); ``(generation_id, slot)`` is unique.
    """

    __tablename__ = "candidates"
    __table_args__ = (
        status_check(CandidateStatus),
        UniqueConstraint("generation_id", "slot"),
        Index(None, "search_id", "run_id", "generation"),
        # Covering (PostgreSQL): a search's counts, progress and budget (GET /searches/{id}), one aggregate by run
        # and status, read the index alone and in the aggregate's order (migration 0017).
        Index(None, "search_id", "run_id", "status", postgresql_include=list(SUMMARY_INDEX_INCLUDES)),
        # A page filtered by status in the default order (id), and its count.
        Index(None, "search_id", "status", "id"),
        # Covering (PostgreSQL): the sample of a huge search's columns (server.store.columns, migration 0017).
        Index(None, "search_id", "id", postgresql_include=list(COLUMNS_INDEX_INCLUDES)),
        Index(None, "search_id", "flops"),
        Index(None, "search_id", "penalty"),
        Index(None, "run_id", "status"),
        Index(None, "cache_key", "status"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    search_id: Mapped[int] = mapped_column(ForeignKey("searches.id", ondelete="CASCADE"))
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    generation_id: Mapped[int] = mapped_column(ForeignKey("generations.id", ondelete="CASCADE"))
    generation: Mapped[int] = mapped_column(Integer)
    slot: Mapped[int | None] = mapped_column(Integer, default=None)
    genome: Mapped[dict[str, Any]] = mapped_column()
    canonical: Mapped[str] = mapped_column(Text)
    hash: Mapped[str] = mapped_column(String(16))
    mutation: Mapped[str | None] = mapped_column(Text, default=None)
    status: Mapped[CandidateStatus] = mapped_column(StatusType(CandidateStatus), default=CandidateStatus.QUEUED)
    flops: Mapped[int] = mapped_column(BigInteger)
    params: Mapped[int] = mapped_column(BigInteger)
    predicted_latency_s: Mapped[float] = mapped_column(Float)
    flash_bytes: Mapped[int] = mapped_column(BigInteger)
    peak_ram_bytes: Mapped[int] = mapped_column(BigInteger)
    fits_device: Mapped[bool] = mapped_column()
    """Whether it runs on its device: since migration 0011 the predicted arena in SRAM and the predicted file in
    flash, at its search's precision; before, the float32 ``peak_ram_bytes`` and ``flash_bytes``."""
    predicted_arena_bytes: Mapped[int | None] = mapped_column(BigInteger, default=None)
    """The TensorFlow Lite Micro arena predicted at its search's precision (NULL: recorded before migration 0011)."""
    predicted_tflite_bytes: Mapped[int | None] = mapped_column(BigInteger, default=None)
    """The ``.tflite`` file size predicted at its search's precision (NULL: recorded before migration 0011)."""
    device_profile_id: Mapped[int | None] = mapped_column(ForeignKey("device_profiles.id"), default=None)
    """The device profile its latency and fit were judged on (its search's; NULL only if never recorded)."""
    flops_threshold: Mapped[int | None] = mapped_column(BigInteger, default=None)
    """The Flops threshold it was judged against (its run's; NULL only if never recorded)."""
    rejection_reason: Mapped[str | None] = mapped_column(Text, default=None)
    cache_key: Mapped[str | None] = mapped_column(String(64), default=None)
    cached_from_id: Mapped[int | None] = mapped_column(ForeignKey("candidates.id", ondelete="SET NULL"), default=None)
    parent_candidate_id: Mapped[int | None] = mapped_column(ForeignKey("candidates.id", ondelete="SET NULL"),
                                                            default=None)
    """The candidate it was mutated from (NULL: a random sample, or the run's start genome)."""
    val_acc_background: Mapped[float | None] = mapped_column(Float, default=None)
    val_acc_grasp: Mapped[float | None] = mapped_column(Float, default=None)
    val_acc_dont_grasp: Mapped[float | None] = mapped_column(Float, default=None)
    val_acc_mean: Mapped[float | None] = mapped_column(Float, default=None)
    val_miou: Mapped[float | None] = mapped_column(Float, default=None)
    val_loss: Mapped[float | None] = mapped_column(Float, default=None)
    penalty: Mapped[float | None] = mapped_column(Float, default=None)
    epochs_run: Mapped[int | None] = mapped_column(Integer, default=None)
    train_seconds: Mapped[float | None] = mapped_column(Float, default=None)
    images_trained: Mapped[int | None] = mapped_column(BigInteger, default=None)
    """Training crops × epochs it was trained for: its share of the search's training budget."""
    history: Mapped[list[Any] | None] = mapped_column(default=None)
    """The learning curve: one :class:`~core.results.EpochRecord` (as JSON) per epoch trained."""
    rung: Mapped[int | None] = mapped_column(Integer, default=None)
    """Its rung of successive halving (0 first; NULL under full fidelity)."""
    epochs_target: Mapped[int | None] = mapped_column(Integer, default=None)
    """The epochs in all its (last) training job trains up to: its rung's, or the recipe's."""
    fully_trained: Mapped[bool] = mapped_column(Boolean, default=True, server_default=true())
    """False while its result is of a halving rung below the recipe's epochs: it may not be a parent or best."""
    inherited: Mapped[dict[str, Any] | None] = mapped_column(default=None)
    """What it took from its parent's trained weights (weight inheritance; NULL: fresh weights)."""
    predicted_accuracy: Mapped[float | None] = mapped_column(Float, default=None)
    """The mean validation accuracy the search's performance predictor expected before it trained (NULL: no
    predictor ranked it)."""
    proxies: Mapped[dict[str, Any] | None] = mapped_column(default=None)
    """Zero-cost proxies of its untrained network, from one batch (name → score, null where that proxy failed;
    NULL: not computed)."""
    prune_reason: Mapped[str | None] = mapped_column(Text, default=None)
    """Why its training stopped early (a ``prune`` search): its curve could not plausibly reach its generation's
    best; its result is then of ``epochs_run`` epochs and it is not ``fully_trained``. NULL: not pruned."""
    simulated: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    """Whether its result was made up by a simulated trainer (``AFFNAS_TRAINER=simulated``), not trained."""
    worker: Mapped[str | None] = mapped_column(Text, default=None)
    job_id: Mapped[str | None] = mapped_column(Text, default=None)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    progress_epoch: Mapped[int | None] = mapped_column(Integer, default=None)
    progress_loss: Mapped[float | None] = mapped_column(Float, default=None)
    heartbeat_at: Mapped[datetime | None] = mapped_column(default=None)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(default=None)
    finished_at: Mapped[datetime | None] = mapped_column(default=None)


class CandidateCheckpoint(Base):
    """A child's training checkpoint (:mod:`worker.checkpoints`): to go on at its next rung, or to be inherited."""

    __tablename__ = "candidate_checkpoints"

    candidate_id: Mapped[int] = mapped_column(ForeignKey("candidates.id", ondelete="CASCADE"), primary_key=True)
    epochs: Mapped[int] = mapped_column(Integer)
    """Epochs trained when it was taken."""
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    sha256: Mapped[str] = mapped_column(String(64))
    content: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


# A page of the most accurate first (``sort=-val_accuracy.mean``), with or without a status filter, and one
# filtered by status in selection order (``sort=penalty``) read their index in the page's order, ties by id
# (migration 0017): no sort of every matching row. ``DESC`` is ``NULLS LAST`` on SQLite already (it has no NULLS
# in an index: see the migration).
Index("ix_candidates_search_id_status_accuracy", Candidate.search_id, Candidate.status,
      Candidate.val_acc_mean.desc().nulls_last(), Candidate.id)
Index("ix_candidates_search_id_accuracy", Candidate.search_id, Candidate.val_acc_mean.desc().nulls_last(),
      Candidate.id)
Index(None, Candidate.search_id, Candidate.status, Candidate.penalty, Candidate.id)


# -- a child's result in its columns -------------------------------------------------------
RESULT_COLUMNS: tuple[str, ...] = (
    "val_acc_background", "val_acc_grasp", "val_acc_dont_grasp", "val_acc_mean", "val_miou", "val_loss",
    "penalty", "epochs_run", "train_seconds", "images_trained", "history", "proxies", "simulated",
)
"""The candidate columns that hold an :class:`~core.results.EvaluationResult` (a cached child copies them)."""


def result_columns(result: EvaluationResult) -> dict[str, Any]:
    """The candidate column values of ``result``, keyed as :data:`RESULT_COLUMNS`."""
    acc = result.val_accuracy
    return {
        "val_acc_background": acc.background, "val_acc_grasp": acc.grasp, "val_acc_dont_grasp": acc.dont_grasp,
        "val_acc_mean": acc.mean, "val_miou": result.val_miou, "val_loss": result.val_loss,
        "penalty": result.penalty, "epochs_run": result.epochs_run, "train_seconds": result.train_seconds,
        "images_trained": result.n_train * result.epochs_run,
        "history": [record.model_dump() for record in result.history], "proxies": result.proxies,
        "simulated": result.simulated,
    }


def val_accuracy_of(row: Any) -> ValAccuracy | None:
    """The per-class validation accuracy of a candidate row, or ``None`` unless every class is scored."""
    acc = ValAccuracy.model_construct(background=row.val_acc_background, grasp=row.val_acc_grasp,
                                      dont_grasp=row.val_acc_dont_grasp, mean=row.val_acc_mean)
    return acc if acc.complete() else None  # columns written from a validated result: no need to check again


__all__ = [
    "ID_MAX", "NAMING_CONVENTION", "RESULT_COLUMNS", "ApiKey", "Base", "BoardMeasurement", "Candidate",
    "CandidateCheckpoint", "Dataset", "DeviceProfileRow", "FinalArtifact", "FinalModel", "Generation", "Run",
    "Search", "Team", "WorkerToken", "result_columns", "val_accuracy_of",
]
