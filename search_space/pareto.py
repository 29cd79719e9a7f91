"""Multi-objective selection (NSGA-II, Deb et al. 2002) and the front's hypervolume: pure, no I/O, no numpy.

A *point* is a tuple of objectives, every one minimised. A pareto search's points are
:class:`Objectives`: the validation error (the candidate's penalty), the predicted latency
in seconds and the predicted TFLM arena in bytes at the search's precision
(:func:`genome_objectives`).

- :func:`pareto_fronts` / :func:`pareto_ranks`: fast non-dominated sorting (Deb et al. 2002,
  §III.A). Rank 0 is the non-dominated front; equal points dominate neither and share a rank.
- :func:`crowding_distances`: each member's crowding distance within its front (§III.B); the
  members at either end of an objective's range are infinitely far.
- :func:`selection_order`: the total order every selection uses: the lower rank, then the
  larger crowding distance, then the lower index. The index is the caller's tie-break: pass
  the points in the order that should win ties (the planner: slot, then id; the NSGA-II
  strategy: youngest first). :func:`standings` is the same order as a position per point.
- :func:`survivor_selection`: NSGA-II's elitist selection of P from a pool (whole fronts by
  rank, the last one cut by crowding), the first P of :func:`selection_order`.
- :func:`binary_tournament`: the crowded-comparison tournament that picks a parent.
- :func:`hypervolume`: the exact volume a set of points dominates up to a reference point
  (any number of objectives by slicing on the last one; exact for three).
- :func:`front_spread`: k members of a front spread along latency (the final trainings).

A NaN objective counts as ``+inf`` (as a NaN penalty loses every tournament of ``aging``).

The reference point
-------------------
A pareto search's hypervolume is taken in an :class:`ObjectiveSpace`, one per run, fixed
before the first generation (:meth:`ObjectiveSpace.for_run`), so the figures of every
generation of one search compare with each other:

- the *reference* (worst) corner is error 1.0 (a network that is never right), the run's
  upper latency bound (the predicted latency of its Flops threshold, the largest
  multiplier's) and the device's SRAM in bytes (an arena that fills the board);
- the *ideal* corner is error 0, the device's latency at zero Flops (its fixed cost,
  ``intercept_s``) and 0 bytes.

Each objective is normalised to ``(value - ideal) / (reference - ideal)``. On the linear
latency model (eq. 4) the latency axis is then exactly ``flops / flops_threshold``, the arena
axis ``arena / sram`` and the error axis the error itself: three shares of a budget, whatever
the board, its speed or the multiplier. The hypervolume of the normalised points up to
``(1, 1, 1)`` is the share of the box between a perfect network and the worst admissible one
that the front dominates, a number in [0, 1] that compares across generations, searches and
devices. A point on or beyond the reference in any objective adds nothing: an error of 1.0 or
more (possible under the ``val_loss`` penalty), an arena over the SRAM (under ``constraints:
["latency"]``, a network that does not fit the board adds nothing to the front's worth).
Every child of the run is under its Flops threshold, so the latency axis never excludes one
(one exactly on its threshold adds nothing, as a point on the reference does).
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from search_space.arena import ArenaPrecision, predicted_arena_bytes
from search_space.cost import genome_flops
from search_space.devices import DeviceProfile
from search_space.genome import Genome

Point = tuple[float, ...]
"""Objectives, each minimised."""

LATENCY_AXIS = 1
"""The position of the predicted latency in an :class:`Objectives` point."""
REFERENCE_ERROR = 1.0
"""The hypervolume's worst error: a network that is never right (the ``accuracy`` penalty's maximum)."""


# -- the objectives of a pareto search -----------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Objectives:
    """What a pareto search minimises for one candidate."""

    error: float
    """The validation error: the candidate's penalty."""
    predicted_latency_s: float
    predicted_arena_bytes: int
    """The TFLM arena at the search's precision (:func:`search_space.arena.predicted_arena_bytes`)."""

    @property
    def point(self) -> Point:
        return (self.error, self.predicted_latency_s, float(self.predicted_arena_bytes))


def genome_objectives(penalty: float, genome: Genome, device: DeviceProfile, precision: ArenaPrecision) -> Objectives:
    """A trained genome's objectives on ``device`` at ``precision``: its penalty, predicted latency and arena."""
    return Objectives(penalty, device.predicted_latency_s(genome_flops(genome)),
                      predicted_arena_bytes(genome, precision))


@dataclass(frozen=True, slots=True)
class ObjectiveSpace:
    """Where one run's hypervolume is taken: its ideal and reference corners (see the module docstring)."""

    ideal: Objectives
    reference: Objectives

    def __post_init__(self) -> None:
        for name, low, high in zip(("error", "predicted_latency_s", "predicted_arena_bytes"), self.ideal.point,
                                   self.reference.point, strict=True):
            if not (math.isfinite(low) and math.isfinite(high) and high > low):
                raise ValueError(f"{name}: the reference ({high!r}) must be finite and above the ideal ({low!r})")

    @classmethod
    def for_run(cls, device: DeviceProfile, flops_threshold: int) -> ObjectiveSpace:
        """Error 0 to 1, the device's latency at 0 Flops to at ``flops_threshold``, 0 bytes to its SRAM."""
        return cls(ideal=Objectives(0.0, device.predicted_latency_s(0), 0),
                   reference=Objectives(REFERENCE_ERROR, device.predicted_latency_s(flops_threshold),
                                        device.sram_bytes))

    def normalised(self, objectives: Objectives) -> Point:
        """Each objective as a share of the way from the ideal (0) to the reference (1)."""
        return tuple((value - low) / (high - low) for value, low, high
                     in zip(objectives.point, self.ideal.point, self.reference.point, strict=True))

    def hypervolume(self, objectives: Iterable[Objectives]) -> float:
        """The normalised hypervolume in [0, 1] of ``objectives`` (of their front: dominated points add nothing)."""
        return hypervolume([self.normalised(o) for o in objectives], (1.0, 1.0, 1.0))

    def hypervolume_by_generation(self, entries: Iterable[tuple[int, Objectives]]) -> list[tuple[int, float]]:
        """``(generation, hypervolume)`` for every generation in ``entries`` (ascending), of all up to it."""
        by_generation: dict[int, list[Point]] = {}
        for generation, objectives in entries:
            by_generation.setdefault(generation, []).append(self.normalised(objectives))
        so_far: list[Point] = []
        volumes = []
        for generation in sorted(by_generation):
            so_far = [so_far[i] for i in non_dominated(so_far)] + by_generation[generation]
            volumes.append((generation, hypervolume(so_far, (1.0, 1.0, 1.0))))
        return volumes


# -- non-dominated sorting and crowding ------------------------------------------------------------------------
def _clean(points: Sequence[Sequence[float]]) -> list[Point]:
    """The points as tuples of floats, NaN as ``+inf``; ``ValueError`` unless they all have the same length >= 1."""
    cleaned = [tuple(math.inf if math.isnan(v) else float(v) for v in p) for p in points]
    lengths = {len(p) for p in cleaned}
    if len(lengths) > 1 or 0 in lengths:
        raise ValueError(f"points: every point needs the same number (at least 1) of objectives, got {sorted(lengths)}")
    return cleaned


def dominates(a: Sequence[float], b: Sequence[float]) -> bool:
    """Whether ``a`` is no worse than ``b`` in every objective and better in one (NaN: ``+inf``)."""
    x, y = _clean([a, b])
    return all(u <= v for u, v in zip(x, y, strict=True)) and x != y


def _dominates(x: Point, y: Point) -> bool:
    better = False
    for u, v in zip(x, y, strict=True):
        if u > v:
            return False
        better = better or u < v
    return better


def pareto_fronts(points: Sequence[Sequence[float]]) -> list[list[int]]:
    """Fast non-dominated sorting: the indices of each front, best first, each front in ascending index order."""
    return _fronts(_clean(points))


def _fronts(cleaned: list[Point]) -> list[list[int]]:
    n = len(cleaned)
    dominated_by_me: list[list[int]] = [[] for _ in range(n)]
    dominators = [0] * n
    for i in range(n):
        for j in range(i + 1, n):
            if _dominates(cleaned[i], cleaned[j]):
                dominated_by_me[i].append(j)
                dominators[j] += 1
            elif _dominates(cleaned[j], cleaned[i]):
                dominated_by_me[j].append(i)
                dominators[i] += 1
    fronts: list[list[int]] = []
    current = [i for i in range(n) if dominators[i] == 0]
    while current:
        fronts.append(current)
        following: list[int] = []
        for i in current:
            for j in dominated_by_me[i]:
                dominators[j] -= 1
                if dominators[j] == 0:
                    following.append(j)
        current = sorted(following)
    return fronts


def pareto_ranks(points: Sequence[Sequence[float]]) -> list[int]:
    """Each point's front (0: non-dominated), as :func:`pareto_fronts` sorts them."""
    ranks = [0] * len(points)
    for rank, front in enumerate(pareto_fronts(points)):
        for i in front:
            ranks[i] = rank
    return ranks


def non_dominated(points: Sequence[Sequence[float]]) -> list[int]:
    """The indices of the points no other point dominates, ascending (none for no points)."""
    fronts = pareto_fronts(points)
    return fronts[0] if fronts else []


def crowding_distances(points: Sequence[Sequence[float]], front: Sequence[int]) -> list[float]:
    """The crowding distance of each member of ``front`` (indices into ``points``), in ``front``'s order.

    Per objective, the members sorted by value (ties: the lower index first): the first and
    the last are infinitely far, every other adds the gap between its neighbours over the
    front's range. An objective the whole front shares (or whose range is not finite) adds
    nothing to an inner member and makes no end infinite; a front of one or two is all ends.
    """
    return _crowding(_clean(points), front)


def _crowding(cleaned: list[Point], front: Sequence[int]) -> list[float]:
    if len(front) <= 2:
        return [math.inf] * len(front)
    distance = dict.fromkeys(front, 0.0)
    for axis in range(len(cleaned[front[0]])):
        ordered = sorted(front, key=lambda i: (cleaned[i][axis], i))
        low, high = cleaned[ordered[0]][axis], cleaned[ordered[-1]][axis]
        if not high > low:
            continue
        distance[ordered[0]] = distance[ordered[-1]] = math.inf
        if not math.isfinite(high - low):
            continue
        for before, member, after in zip(ordered, ordered[1:], ordered[2:], strict=False):
            distance[member] += (cleaned[after][axis] - cleaned[before][axis]) / (high - low)
    return [distance[i] for i in front]


def selection_order(points: Sequence[Sequence[float]]) -> list[int]:
    """Every index, best first: the lower rank, then the larger crowding distance, then the lower index."""
    cleaned = _clean(points)
    keys: dict[int, tuple[int, float, int]] = {}
    for rank, front in enumerate(_fronts(cleaned)):
        for i, distance in zip(front, _crowding(cleaned, front), strict=True):
            keys[i] = (rank, -distance, i)
    return sorted(keys, key=keys.__getitem__)


def standings(points: Sequence[Sequence[float]]) -> list[int]:
    """Each point's position in :func:`selection_order` (0: the best), for :func:`binary_tournament`."""
    positions = [0] * len(points)
    for position, i in enumerate(selection_order(points)):
        positions[i] = position
    return positions


def survivor_selection(points: Sequence[Sequence[float]], size: int) -> list[int]:
    """NSGA-II's survivors of a pool: the first ``size`` of :func:`selection_order` (all of a smaller pool).

    Whole fronts are taken by rank while they fit; the front that does not is cut by
    crowding distance, the most isolated kept.
    """
    if size < 0:
        raise ValueError(f"size: must not be negative (got {size})")
    return selection_order(points)[:size]


def binary_tournament(standing: Sequence[int], rng: random.Random) -> int:
    """The index of the better of two distinct members drawn uniformly (the lower ``standing`` wins).

    ``standing`` is :func:`standings` of the population. A population of one is its own winner
    and ``rng`` is not used.
    """
    if not standing:
        raise ValueError("standing: the population must hold at least one member")
    if len(standing) == 1:
        return 0
    a, b = rng.sample(range(len(standing)), 2)
    return a if standing[a] < standing[b] else b


# -- hypervolume ------------------------------------------------------------------------------------------------
def hypervolume(points: Sequence[Sequence[float]], reference: Sequence[float]) -> float:
    """The volume dominated by ``points`` and bounded by ``reference`` (every objective minimised).

    Exact: the union of the boxes ``[p, reference]``, by slices along the last objective
    (each slice a hypervolume one objective down; two objectives are one sweep). A point not
    strictly better than ``reference`` in every objective adds nothing. ``reference`` must be
    finite and have as many objectives as every point.
    """
    ref = tuple(float(r) for r in reference)
    if not ref or not all(math.isfinite(r) for r in ref):
        raise ValueError(f"reference: must be at least one finite number per objective (got {reference!r})")
    cleaned = _clean(points)
    if cleaned and len(cleaned[0]) != len(ref):
        raise ValueError(f"points: {len(cleaned[0])} objectives, but the reference has {len(ref)}")
    inside = [p for p in cleaned if all(v < r for v, r in zip(p, ref, strict=True))]
    return _sliced_volume(inside, ref)


def _sliced_volume(points: list[Point], ref: Point) -> float:
    if not points:
        return 0.0
    if len(ref) == 1:
        return ref[0] - min(p[0] for p in points)
    if len(ref) == 2:
        return _area(points, ref)
    ordered = sorted(points, key=lambda p: p[-1])
    volume = 0.0
    below: list[Point] = []
    for i, p in enumerate(ordered):
        below.append(p[:-1])
        top = ordered[i + 1][-1] if i + 1 < len(ordered) else ref[-1]
        if top > p[-1]:
            volume += _sliced_volume([below[j] for j in non_dominated(below)] if len(ref) > 3 else below,
                                     ref[:-1]) * (top - p[-1])
    return volume


def _area(points: list[Point], ref: Point) -> float:
    """The area of the union of the rectangles ``[p, ref]``: one sweep by the first objective."""
    area = 0.0
    lowest = ref[1]
    for x, y in sorted(points):
        if y < lowest:
            area += (ref[0] - x) * (lowest - y)
            lowest = y
    return area


# -- final trainings ---------------------------------------------------------------------------------------------
def front_spread(points: Sequence[Sequence[float]], k: int, axis: int = LATENCY_AXIS) -> list[int]:
    """``k`` of ``points`` (a front's members) spread along ``axis`` (latency), as indices in ascending latency.

    All of them when there are at most ``k``. One is the lowest error (the first objective;
    ties: the lower latency, then the lower index), as a threshold run's final model is its
    lowest penalty. Otherwise the fastest and the slowest, then again and again the member
    farthest from those already chosen (ties: the lower latency, then the lower index). Distances are taken on
    the logarithm of latency when every latency is positive, as the paper's budgets
    (×0.25 … ×6) are spaced by ratios, and on latency itself otherwise.
    """
    if k < 1:
        raise ValueError(f"k: must be at least 1 (got {k})")
    cleaned = _clean(points)
    by_axis = sorted(range(len(cleaned)), key=lambda i: (cleaned[i][axis], i))
    if len(by_axis) <= k:
        return by_axis
    if k == 1:
        return [min(by_axis, key=lambda i: (cleaned[i][0], cleaned[i][axis], i))]
    values = [cleaned[i][axis] for i in range(len(cleaned))]
    if all(0 < v < math.inf for v in values):
        values = [math.log(v) for v in values]
    chosen = [by_axis[0], by_axis[-1]]
    rest = by_axis[1:-1]
    while len(chosen) < k:
        gaps = [min(abs(values[i] - values[c]) for c in chosen) for i in rest]
        best = max(range(len(rest)), key=lambda j: (gaps[j], -j))
        chosen.append(rest.pop(best))
    return sorted(chosen, key=lambda i: (cleaned[i][axis], i))
