"""The API's reads and writes: every method of :class:`Store` is one transaction.

Routes and the command line call the store and get frozen snapshots (pydantic models or
dataclasses) back, never ORM rows. The store writes only teams and keys itself; a
submitted search is recorded by :func:`core.planner.create_search`, and every later
change of state is the planner's too.
"""

from __future__ import annotations

import hashlib
import secrets
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import ColumnElement, Select, func, select, text
from sqlalchemy.orm import Session, sessionmaker

from core import planner
from core.catalog import DatasetSpec
from core.db.models import (
    ApiKey,
    BoardMeasurement,
    Candidate,
    Dataset,
    DeviceProfileRow,
    FinalArtifact,
    FinalModel,
    Generation,
    Run,
    Search,
    Team,
)
from core.db.types import utcnow
from core.states import BARRIER_DONE, FINISHED, RANKED, CandidateStatus, FinalStatus, SearchStatus
from search_space.devices import DeviceProfile
from search_space.space import SearchSpace, minimal_parent
from server import views
from server.schemas import (
    BoardMeasurementOut,
    CandidateColumns,
    CandidateDetail,
    CandidatePage,
    SearchOut,
    SearchPage,
    SearchProgress,
    SearchRequest,
    TrainingBudget,
)

KEY_PREFIX = "affnas_"
KEY_PREFIX_CHARS = len(KEY_PREFIX) + 8
"""Leading characters of a key stored in the clear to name it (``affnas_`` and 8 random ones)."""

SORT_COLUMNS: dict[str, Any] = {
    "id": Candidate.id,
    "flops": Candidate.flops,
    "params": Candidate.params,
    "predicted_latency_s": Candidate.predicted_latency_s,
    "flash_bytes": Candidate.flash_bytes,
    "peak_ram_bytes": Candidate.peak_ram_bytes,
    "val_loss": Candidate.val_loss,
    "val_miou": Candidate.val_miou,
    "penalty": Candidate.penalty,
    "train_seconds": Candidate.train_seconds,
    "epochs_run": Candidate.epochs_run,
    "generation": Candidate.generation,
    "created_at": Candidate.created_at,
    "finished_at": Candidate.finished_at,
    "val_accuracy.mean": Candidate.val_acc_mean,
    "val_accuracy.background": Candidate.val_acc_background,
    "val_accuracy.grasp": Candidate.val_acc_grasp,
    "val_accuracy.dont_grasp": Candidate.val_acc_dont_grasp,
}
"""Sort keys of ``GET /searches/{id}/candidates`` (``-key`` for descending)."""


@dataclass(frozen=True, slots=True)
class TeamInfo:
    id: int
    name: str


@dataclass(frozen=True, slots=True)
class KeyInfo:
    id: int
    team: str
    key_prefix: str
    revoked: bool


@dataclass(frozen=True, slots=True)
class CandidateQuery:
    """Filters, order and page of a candidates listing; ``sort`` is a key of SORT_COLUMNS, maybe ``-``-prefixed."""

    run: int | None = None
    statuses: tuple[CandidateStatus, ...] = ()
    generation: int | None = None
    sort: str = "id"
    limit: int = 50
    offset: int = 0


@dataclass(frozen=True, slots=True)
class FinalFile:
    """One file of a run's final model: the model's status, and the file's bytes from the store.

    ``legacy_path`` is where a final model recorded before the store kept artifacts left the
    file (on the disk of the host that trained it); ``None`` for every newer one.
    """

    status: FinalStatus
    content: bytes | None
    sha256: str | None
    legacy_path: str | None


def hash_key(key: str) -> str:
    """The stored form of an API key: sha256, hex."""
    return hashlib.sha256(key.encode("utf-8")).hexdigest()


def new_api_key() -> str:
    return KEY_PREFIX + secrets.token_urlsafe(32)


class Store:
    """The SQL store as the API sees it."""

    def __init__(self, session_factory: sessionmaker[Session]) -> None:
        self.session_factory = session_factory

    # -- health -----------------------------------------------------------------------------
    def ping(self) -> None:
        """Raise if the database cannot answer a trivial query."""
        with self.session_factory() as session:
            session.execute(text("SELECT 1"))

    # -- teams and keys -----------------------------------------------------------------------
    def create_team(self, name: str) -> tuple[TeamInfo, str]:
        """A new team and its first API key (returned once, stored only as a hash)."""
        with self.session_factory.begin() as session:
            if session.scalar(select(Team.id).where(Team.name == name)) is not None:
                raise ValueError(f"name: team {name!r} already exists")
            team = Team(name=name)
            session.add(team)
            session.flush()
            key = _add_key(session, team.id)
            return TeamInfo(team.id, team.name), key

    def issue_key(self, team_name: str) -> str:
        """Another API key for an existing team."""
        with self.session_factory.begin() as session:
            team_id = session.scalar(select(Team.id).where(Team.name == team_name))
            if team_id is None:
                raise LookupError(f"team: no team named {team_name!r}")
            return _add_key(session, team_id)

    def revoke_keys(self, key_prefix_or_id: str) -> list[KeyInfo]:
        """Revoke the live key whose id, stored prefix (with or without ``affnas_``) or whole text is given."""
        with self.session_factory.begin() as session:
            prefix = key_prefix_or_id.removesuffix("…")
            if not prefix.startswith(KEY_PREFIX):
                prefix = KEY_PREFIX + prefix
            match: ColumnElement[bool] = ApiKey.key_prefix == prefix
            if key_prefix_or_id.isdigit():
                match = ApiKey.id == int(key_prefix_or_id)
            elif len(key_prefix_or_id) > KEY_PREFIX_CHARS:
                match = ApiKey.key_hash == hash_key(key_prefix_or_id)
            rows = session.execute(
                select(ApiKey, Team.name).join(Team).where(match, ApiKey.revoked_at.is_(None))
            ).all()
            now = utcnow()
            for key, _ in rows:
                key.revoked_at = now
            return [KeyInfo(key.id, team, key.key_prefix, True) for key, team in rows]

    def list_keys(self) -> list[KeyInfo]:
        """Every key of every team (prefix only), teams in name order."""
        with self.session_factory() as session:
            rows = session.execute(select(ApiKey, Team.name).join(Team).order_by(Team.name, ApiKey.id)).all()
            return [KeyInfo(k.id, team, k.key_prefix, k.revoked_at is not None) for k, team in rows]

    def list_teams(self) -> list[TeamInfo]:
        with self.session_factory() as session:
            return [TeamInfo(t.id, t.name) for t in session.scalars(select(Team).order_by(Team.name))]

    def team_for_key(self, key: str) -> TeamInfo | None:
        """The team a live (unrevoked) key belongs to."""
        with self.session_factory() as session:
            row = session.execute(
                select(Team.id, Team.name).join(ApiKey, ApiKey.team_id == Team.id)
                .where(ApiKey.key_hash == hash_key(key), ApiKey.revoked_at.is_(None))
            ).first()
            return TeamInfo(row.id, row.name) if row is not None else None

    # -- searches ---------------------------------------------------------------------------
    def create_search(
        self, team_id: int, request: SearchRequest, dataset: DatasetSpec, device: DeviceProfile, space: SearchSpace,
        device_id: int | None = None, dataset_snapshot: str | None = None,
    ) -> int:
        """Record a validated search (status ``queued``) and one run per multiplier; the search id.

        ``device_id``: the row of the team's own profile ``device`` is (``None``: a built-in).
        ``dataset_snapshot``: the dataset's fingerprint (:mod:`core.dataset_snapshot`; ``None``: not checked).
        """
        new = planner.NewSearch(
            team_id=team_id, dataset=dataset, device=device, space=space, base_flops=request.base_flops_on(device),
            flops_multipliers=tuple(request.flops_multipliers), generations=request.generations,
            children=request.children, recipe=request.recipe(),
            request=request.model_dump(mode="json", exclude_unset=True), device_id=device_id,
            measure_on_board=request.measure_on_board, strategy=request.strategy, mutation_reach=request.mutation,
            fidelity=request.fidelity, inherit=request.inherit, strategy_params=request.strategy_params(),
            dataset_snapshot=dataset_snapshot,
        )
        with self.session_factory.begin() as session:
            return planner.create_search(session, new)

    def list_searches(self, team_id: int, limit: int, offset: int) -> SearchPage:
        """The team's searches, newest first."""
        with self.session_factory() as session:
            total = session.scalar(select(func.count()).select_from(Search).where(Search.team_id == team_id)) or 0
            rows = session.execute(
                _search_select().where(Search.team_id == team_id)
                .order_by(Search.created_at.desc(), Search.id.desc()).limit(limit).offset(offset)
            ).all()
            progress = _progress(session, [s for s, _, _ in rows])
            budgets = _budgets(session, [s.id for s, _, _ in rows])
            items = [views.search_summary(s, dataset, device.name, progress[s.id], budgets[s.id])
                     for s, dataset, device in rows]
            return SearchPage(items=items, total=total, limit=limit, offset=offset)

    def search_status(self, team_id: int, search_id: int) -> SearchStatus | None:
        """The status of the team's search (None when it has no such search)."""
        with self.session_factory() as session:
            return session.scalar(select(Search.status).where(Search.id == search_id, Search.team_id == team_id))

    def get_search(self, team_id: int, search_id: int) -> SearchOut | None:
        """The team's search with its runs, each with its best candidate, counts and final model."""
        with self.session_factory() as session:
            row = session.execute(
                _search_select().where(Search.id == search_id, Search.team_id == team_id)
            ).first()
            if row is None:
                return None
            search, dataset, device = row
            runs = session.scalars(select(Run).where(Run.search_id == search_id).order_by(Run.id)).all()
            counts = _candidate_counts(session, search_id)
            finals = {f.run_id: f for f in session.scalars(
                select(FinalModel).join(Run, FinalModel.run_id == Run.id).where(Run.search_id == search_id)
            )}
            bests = _best_candidates(session, runs)
            names = _device_names(session, list(bests.values()))
            board: dict[int, list[BoardMeasurement]] = {}
            for measurement in session.scalars(select(BoardMeasurement).where(
                    BoardMeasurement.search_id == search_id).order_by(BoardMeasurement.id)):
                board.setdefault(measurement.run_id, []).append(measurement)
            run_views = [
                views.run_out(run, device, bests.get(run.id), counts.get(run.id, _zero_counts()), finals.get(run.id),
                              names, board.get(run.id, []))
                for run in runs
            ]
            summary = views.search_summary(search, dataset, device.name, _progress(session, [search])[search.id],
                                           _budgets(session, [search.id])[search.id])
            return SearchOut(**dict(summary), device_profile=views.device_out(device), runs=run_views)

    def board_measurements(self, team_id: int, search_id: int) -> list[BoardMeasurementOut] | None:
        """Every board measurement of the team's search, oldest first (None when it has no such search)."""
        with self.session_factory() as session:
            if not self._owns(session, team_id, search_id):
                return None
            rows = session.scalars(select(BoardMeasurement).where(BoardMeasurement.search_id == search_id)
                                   .order_by(BoardMeasurement.id))
            return [views.board_measurement_out(row) for row in rows]

    def search_device(self, team_id: int, search_id: int) -> DeviceProfile | None:
        """The device profile the team's search is judged on (None when it has no such search)."""
        with self.session_factory() as session:
            device = session.scalars(select(DeviceProfileRow).join(Search, Search.device_id == DeviceProfileRow.id)
                                     .where(Search.id == search_id, Search.team_id == team_id)).first()
            return device.profile() if device is not None else None

    def candidate_columns(self, team_id: int, search_id: int) -> CandidateColumns | None:
        """Every candidate of the team's search as columns (one query, narrow rows), for plotting."""
        with self.session_factory() as session:
            if not self._owns(session, team_id, search_id):
                return None
            rows = session.execute(
                select(Candidate.id, Candidate.run_id, Candidate.generation, Candidate.status, Candidate.flops,
                       Candidate.predicted_latency_s, Candidate.val_acc_mean, Candidate.penalty,
                       Candidate.fits_device, Candidate.canonical)
                .where(Candidate.search_id == search_id).order_by(Candidate.id)
            ).all()
            ids, runs, generations, statuses, flops, latencies, accuracies, penalties, fits, canonicals = (
                [list(column) for column in zip(*rows, strict=True)] if rows else [[] for _ in range(10)])
            return CandidateColumns.model_construct(
                id=ids, run=runs, generation=generations, status=statuses, flops=flops,
                predicted_latency_s=latencies, val_accuracy_mean=accuracies, penalty=penalties, fits_device=fits,
                canonical=canonicals,
            )

    def candidate_detail(self, team_id: int, search_id: int, candidate_id: int) -> CandidateDetail | None:
        """One candidate of the team's search with its parent, learning curve, network and the device."""
        with self.session_factory() as session:
            row = session.execute(
                select(Candidate, Search, DeviceProfileRow).join(Search, Search.id == Candidate.search_id)
                .join(DeviceProfileRow, DeviceProfileRow.id == Search.device_id)
                .where(Candidate.id == candidate_id, Candidate.search_id == search_id, Search.team_id == team_id)
            ).first()
            if row is None:
                return None
            candidate, search, device = row
            parent_id = candidate.parent_candidate_id or session.scalar(  # older rows: the generation's parent
                select(Generation.parent_candidate_id).where(Generation.id == candidate.generation_id))
            parent = session.get(Candidate, parent_id) if parent_id is not None else None
            start = minimal_parent(SearchSpace.from_overrides(search.search_space))
            return views.candidate_detail(candidate, parent, start, device, _device_names(session, [candidate]))

    @staticmethod
    def _owns(session: Session, team_id: int, search_id: int) -> bool:
        return session.scalar(select(Search.id).where(Search.id == search_id, Search.team_id == team_id)) is not None

    def list_candidates(self, team_id: int, search_id: int, query: CandidateQuery) -> CandidatePage | None:
        """One page of the search's candidates (None when the team has no such search)."""
        with self.session_factory() as session:
            owned = session.scalar(select(Search.id).where(Search.id == search_id, Search.team_id == team_id))
            if owned is None:
                return None
            where = _candidate_filters(search_id, query)
            # Order and page the narrow ids first, then join the page's wide rows (genome JSON)
            # to them: sorting whole rows would spill the sort to disk on a large search.
            order = _candidate_order(query.sort)
            page_ids = (
                select(Candidate.id).where(*where).order_by(*order).limit(query.limit).offset(query.offset)
            ).subquery()
            rows = session.execute(
                select(*Candidate.__table__.columns).join(page_ids, page_ids.c.id == Candidate.id).order_by(*order)
            ).all()
            names = _device_names(session, rows)
            items = [views.candidate_out(row, names) for row in rows]
            if 0 < len(items) < query.limit or (not items and query.offset == 0):
                total = query.offset + len(items)  # a partial page is the last one: no need to count
            else:
                total = session.scalar(select(func.count()).select_from(Candidate).where(*where)) or 0
            return CandidatePage(items=items, total=total, limit=query.limit, offset=query.offset)

    def final_file(self, team_id: int, search_id: int, run_id: int, kind: str) -> FinalFile | None:
        """File ``kind`` of the final model of the team's run (None when there is no such run or no final model)."""
        with self.session_factory() as session:
            row = session.scalar(
                select(FinalModel).join(Run, FinalModel.run_id == Run.id).join(Search, Run.search_id == Search.id)
                .where(Run.id == run_id, Search.id == search_id, Search.team_id == team_id)
            )
            if row is None:
                return None
            stored = session.execute(
                select(FinalArtifact.content, FinalArtifact.sha256)
                .where(FinalArtifact.final_model_id == row.id, FinalArtifact.kind == kind)
            ).one_or_none()
            legacy = {"onnx": row.onnx_path, "overlay": row.overlay_path, "metrics": row.metrics_path,
                      "weights": row.weights_path}.get(kind)
            return FinalFile(status=row.status, content=stored.content if stored else None,
                             sha256=stored.sha256 if stored else None, legacy_path=legacy)

    def run_exists(self, team_id: int, search_id: int, run_id: int) -> bool:
        with self.session_factory() as session:
            found = session.scalar(
                select(Run.id).join(Search, Run.search_id == Search.id)
                .where(Run.id == run_id, Search.id == search_id, Search.team_id == team_id)
            )
            return found is not None


# -- helpers (inside a transaction) -------------------------------------------------------------
def _add_key(session: Session, team_id: int) -> str:
    key = new_api_key()
    session.add(ApiKey(team_id=team_id, key_hash=hash_key(key), key_prefix=key[:KEY_PREFIX_CHARS]))
    return key


def _search_select() -> Select[Search, str, DeviceProfileRow]:
    return (
        select(Search, Dataset.name, DeviceProfileRow)
        .join(Dataset, Search.dataset_id == Dataset.id)
        .join(DeviceProfileRow, Search.device_id == DeviceProfileRow.id)
    )


def _device_names(session: Session, rows: Sequence[Any]) -> dict[int, str]:
    """The names of the device profiles that judged ``rows`` (candidates), by profile id."""
    ids = {row.device_profile_id for row in rows if row.device_profile_id is not None}
    if not ids:
        return {}
    return dict(session.execute(select(DeviceProfileRow.id, DeviceProfileRow.name)
                                .where(DeviceProfileRow.id.in_(ids))).all())


def _zero_counts() -> dict[str, int]:
    return {status.value: 0 for status in CandidateStatus}


def _candidate_counts(session: Session, search_id: int) -> dict[int, dict[str, int]]:
    counts: dict[int, dict[str, int]] = {}
    rows = session.execute(
        select(Candidate.run_id, Candidate.status, func.count())
        .where(Candidate.search_id == search_id).group_by(Candidate.run_id, Candidate.status)
    ).all()
    for run_id, status, n in rows:
        counts.setdefault(run_id, _zero_counts())[status] = n
    return counts


def _progress(session: Session, searches: Sequence[Search]) -> dict[int, SearchProgress]:
    """For each search: children done (trained, cached or failed) and final trainings ended, against planned."""
    ids = [s.id for s in searches]
    done: dict[int, int] = {search_id: n for search_id, n in session.execute(
        select(Candidate.search_id, func.count()).where(
            Candidate.search_id.in_(ids), Candidate.slot.is_not(None), Candidate.status.in_(BARRIER_DONE))
        .group_by(Candidate.search_id)
    )}
    finals: dict[int, int] = {search_id: n for search_id, n in session.execute(
        select(Run.search_id, func.count()).join(FinalModel, FinalModel.run_id == Run.id)
        .where(Run.search_id.in_(ids), FinalModel.status.in_(FINISHED)).group_by(Run.search_id)
    )}
    return {s.id: SearchProgress(children_done=done.get(s.id, 0),
                                 children_planned=len(s.flops_multipliers) * s.generations * s.children,
                                 finals_done=finals.get(s.id, 0), finals_planned=len(s.flops_multipliers))
            for s in searches}


def _budgets(session: Session, ids: Sequence[int]) -> dict[int, TrainingBudget]:
    """For each search: the children a worker trained to a result, their images × epochs and training seconds."""
    budgets = {search_id: TrainingBudget(children_trained=0, images_trained=0, train_seconds=0.0) for search_id in ids}
    for search_id, n, images, seconds in session.execute(
        select(Candidate.search_id, func.count(), func.coalesce(func.sum(Candidate.images_trained), 0),
               func.coalesce(func.sum(Candidate.train_seconds), 0.0))
        .where(Candidate.search_id.in_(ids), Candidate.status == CandidateStatus.SUCCEEDED)
        .group_by(Candidate.search_id)
    ):
        budgets[search_id] = TrainingBudget(children_trained=n, images_trained=int(images),
                                            train_seconds=float(seconds))
    return budgets


def _best_candidates(session: Session, runs: Sequence[Run]) -> dict[int, Candidate]:
    """Each run's best: ``runs.best_candidate_id`` once the planner set it (one query for all), else the
    lowest penalty (then id) with a result."""
    chosen = [run.best_candidate_id for run in runs if run.best_candidate_id is not None]
    found = {c.run_id: c for c in session.scalars(select(Candidate).where(Candidate.id.in_(chosen)))} if chosen else {}
    for run in runs:
        if run.best_candidate_id is None:
            best = session.scalar(
                select(Candidate)
                .where(Candidate.run_id == run.id, Candidate.status.in_(RANKED), Candidate.penalty.is_not(None))
                .order_by(Candidate.penalty, Candidate.id).limit(1)
            )
            if best is not None:
                found[run.id] = best
    return found


def _candidate_filters(search_id: int, query: CandidateQuery) -> list[ColumnElement[bool]]:
    where: list[ColumnElement[bool]] = [Candidate.search_id == search_id]
    if query.run is not None:
        where.append(Candidate.run_id == query.run)
    if query.statuses:
        where.append(Candidate.status.in_(query.statuses))
    if query.generation is not None:
        where.append(Candidate.generation == query.generation)
    return where


def _candidate_order(sort: str) -> Sequence[Any]:
    descending = sort.startswith("-")
    key = sort.removeprefix("-")
    column = SORT_COLUMNS[key]
    primary = column.desc() if descending else column.asc()
    if column.expression.nullable:
        primary = primary.nulls_last()
    return (primary,) if key == "id" else (primary, Candidate.id.asc())
