"""``GET /searches/{id}/front``: a pareto search's non-dominated trained candidates and its hypervolume by generation.

The hypervolume is taken in the run's objective space, fixed before its first generation
(:meth:`search_space.pareto.ObjectiveSpace.for_run`); :data:`REFERENCE_TEXT` says where its
corners are, as the route's OpenAPI description and docs/CONTRACT.md do.
"""

from __future__ import annotations

from pydantic import Field

from server.schemas.candidates import CandidateOut
from server.schemas.common import Out
from server.schemas.runs import FinalOut

FRONT_OBJECTIVES: tuple[str, ...] = ("validation_error", "predicted_latency_s", "predicted_arena_bytes")
"""The objectives a pareto search minimises, in the order of a point (:class:`search_space.pareto.Objectives`)."""

REFERENCE_TEXT = (
    "The hypervolume is the share of the box between the ideal point and the reference point that the front "
    "dominates, each objective normalised to (value - ideal) / (reference - ideal): a number in [0, 1] that compares "
    "across generations, searches and devices. The reference (worst) point is validation error 1.0 (a network that "
    "is never right), the predicted latency of the run's Flops threshold (the largest multiplier's) and the device's "
    "SRAM in bytes; the ideal point is error 0, the device's latency at 0 Flops (its intercept) and 0 bytes. A "
    "member on or beyond the reference in any objective (an error of 1 or more, an arena over the SRAM) adds "
    "nothing.")


class ObjectivePoint(Out):
    """A point of the objective space: each objective a pareto search minimises."""

    validation_error: float = Field(description="The validation error: the candidate's penalty (the search's "
                                    "penalty: 1 - mean pixel accuracy, or the validation loss)")
    predicted_latency_s: float = Field(description="Predicted latency on the search's device, seconds")
    predicted_arena_bytes: int = Field(description="Predicted TensorFlow Lite Micro arena at the search's "
                                       "precision, bytes")


class HypervolumeAt(Out):
    generation: int = Field(description="Generation (1-based)")
    hypervolume: float = Field(description="Normalised hypervolume in [0, 1] of every candidate trained in full up to "
                               "and including this generation")


class FrontMember(CandidateOut):
    """A non-dominated trained candidate, as the candidates list serialises it, with its rank and final model."""

    rank_position: int = Field(description="Its position in the run's selection order (0: the best): Pareto rank, "
                               "then crowding distance (descending), then slot and id")
    final: FinalOut | None = Field(description="Its final training, if it was chosen for one (null otherwise)")


class FrontOut(Out):
    """A pareto search's front: its non-dominated fully trained candidates and the hypervolume by generation."""

    search_id: int = Field(description="Search id")
    objectives: list[str] = Field(description="The objectives minimised, in the order of the points: "
                                  + ", ".join(FRONT_OBJECTIVES))
    reference_point: ObjectivePoint = Field(description="The hypervolume's worst corner: error 1.0, the latency of "
                                            "the run's Flops threshold, the device's SRAM")
    ideal_point: ObjectivePoint = Field(description="The hypervolume's best corner: error 0, the device's latency at "
                                        "0 Flops, 0 bytes")
    members: list[FrontMember] = Field(description="The non-dominated fully trained candidates of the run, fastest "
                                       "first (ties: the better rank)")
    hypervolume: list[HypervolumeAt] = Field(description="The front's hypervolume after each generation with a "
                                             "trained candidate, ascending; never decreasing")
