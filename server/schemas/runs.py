"""A run as the API answers it, with its final model: artifacts, measured and predicted figures."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import Field

from core.artifacts import TFLITE_ARTIFACTS
from core.states import FinalStatus, RunStatus, TFLiteStatus, spelled
from search_space.deployment import MEMORY_FIGURES
from server.concepts import PrecisionOut
from server.schemas.candidates import CandidateOut
from server.schemas.common import FLOPS_TEXT, Out, Progress
from server.schemas.measurements import BoardMeasurementOut


class Artifacts(Out):
    onnx: str = Field(description="URL of the ONNX network")
    overlay: str = Field(description="URL of the PNG of predicted affordances over test images")
    metrics: str = Field(description="URL of the test metrics JSON")
    weights: str = Field(description="URL of the PyTorch state dict")
    tflite: str | None = Field(default=None, description="URL of the float32 TensorFlow Lite network (null when the "
                               "worker could not export it: see the final model's tflite_status)")
    tflite_int8: str | None = Field(default=None, description="URL of the full-integer int8 TensorFlow Lite network "
                                    "(null when the worker could not export it)")


class MeasuredFigures(Out):
    arena_bytes: int = Field(description="Arena TensorFlow Lite Micro allocated to run the model (its RAM), bytes")
    flash_bytes: int = Field(description="Size of the .tflite file (what it takes in flash), bytes")


class Measured(Out):
    """What TensorFlow Lite Micro allocated for the final model's two .tflite files, run on every test crop."""

    fp32: MeasuredFigures = Field(description="The float32 .tflite")
    int8: MeasuredFigures = Field(description="The full-integer int8 .tflite")


class PredictedFigures(Out):
    peak_ram_bytes: int = Field(description="Predicted peak float32 activation memory (CONTRACT §2), bytes")
    flash_bytes: int = Field(description="Predicted float32 weights, 4 x params, bytes")
    fp32_arena_bytes: int | None = Field(default=None, description="Predicted TensorFlow Lite Micro arena of the "
                                         "float32 model (search_space.cost.predicted_arena_bytes), bytes")
    int8_arena_bytes: int | None = Field(default=None, description="Predicted TensorFlow Lite Micro arena of the "
                                         "int8 model, bytes")


class FinalFits(Out):
    """Whether each .tflite fits the search's device, on the measured figures: arena in SRAM, file in flash.

    The one at the search's precision is the deliverable (``final.deliverable.fits_device``)."""

    fp32: bool = Field(description="The float32 model fits")
    int8: bool = Field(description="The int8 model fits")


_MEMORIES = ", ".join(f"{name} (the {figure})" for name, figure in MEMORY_FIGURES.items())
_DELIVERED_KINDS = ", ".join(f"{kind} ({precision})" for precision, kind in TFLITE_ARTIFACTS.items())


class Contradiction(Out):
    """A measured figure of the deliverable and the predicted one on different sides of the device's limit."""

    constraint: str = Field(description=f"The memory, named by its constraint: {_MEMORIES}")
    measured_bytes: int = Field(description="As TensorFlow Lite Micro measured it, bytes")
    predicted_bytes: int = Field(description="As the search predicted it for the candidate, bytes")
    limit_bytes: int = Field(description="The device's memory, bytes")
    message: str = Field(description="Both figures in words, e.g. 'sram: measured 1,108,480-byte int8 arena > "
                         "327,680 bytes, predicted 300,000'")


class Deliverable(Out):
    """The file the team ships: the final model's .tflite at the search's precision (the other is exported too)."""

    precision: PrecisionOut
    artifact: str = Field(description=f"Its kind among the final model's artifacts: {_DELIVERED_KINDS}")
    url: str | None = Field(description="Its link (null until it is exported: see tflite_status)")
    fits_device: bool | None = Field(description="Whether it fits the device on the measured figures: arena "
                                     "within the SRAM, file within the flash (null when it was not measured; "
                                     "never judged on a prediction)")
    arena_bytes: int | None = Field(description="Arena TensorFlow Lite Micro allocated for it, bytes (null: not "
                                    "measured)")
    flash_bytes: int | None = Field(description="Size of the file, bytes (null: not measured)")
    predicted_arena_bytes: int = Field(description="Its arena as the search predicted it for the candidate (worked "
                                       "out from its genome where the candidate has none recorded), bytes")
    predicted_tflite_bytes: int = Field(description="Its file size as the search predicted it for the candidate, "
                                        "bytes")
    contradictions: list[Contradiction] = Field(description="Where the measured figures contradict the predicted "
                                                "ones on whether it fits (empty: they agree, or it was not measured)")


class FinalOut(Out):
    """Final training of one of the run's networks (threshold: its best; pareto: a member of its front); metrics
    and artifacts only once succeeded."""

    id: int = Field(description="Final model id (its files are also at /searches/{id}/finals/{final_id}/...)")
    status: FinalStatus = Field(description=spelled(FinalStatus))
    candidate: int = Field(description="Id of the candidate trained in full")
    metrics: dict[str, Any] | None = Field(description="Test metrics (per-class accuracy, F^w_β, grasp descriptors)")
    artifacts: Artifacts | None = Field(description="Links to the files, once succeeded")
    tflite_status: TFLiteStatus | None = Field(
        default=None, description=f"The TensorFlow Lite export, {spelled(TFLiteStatus)}: exported (both files, "
        "measured by TFLM), failed "
        "(tflite_error says why; the ONNX model stands) or unavailable (the worker has no affnas[tflite]); null "
        "until succeeded")
    tflite_error: str | None = Field(default=None, description="Why there are no TFLite files")
    measured: Measured | None = Field(default=None, description="Arena and flash as TensorFlow Lite Micro allocates "
                                      "them for the fp32 and int8 models (null without TFLite files)")
    predicted: PredictedFigures | None = Field(default=None, description="Our predicted figures of the same network")
    fits_device: FinalFits | None = Field(default=None, description="Whether each model fits the device, on the "
                                          "measured figures (null without them); the deliverable's is "
                                          "deliverable.fits_device")
    deliverable: Deliverable = Field(description="The file at the search's precision, the one the team ships: "
                                     "whether it fits on the measured figures, and where they contradict the "
                                     "prediction")
    board: list[BoardMeasurementOut] = Field(default_factory=list, description="Its measurements on the team's "
                                             "board (searches with measure_on_board)")
    progress: Progress | None = Field(description="Training progress while running")
    error: str | None = Field(description="Why the final training failed")
    finished_at: datetime | None = Field(description="UTC")


class GenerationPredictorOut(Out):
    """What the performance predictor did when one generation of a ``predictor`` search was proposed."""

    generation: int = Field(description="The generation's index (1 = the first)")
    model: str | None = Field(description="The regressor that ranked the proposals (null: it could not fit and the "
                              "strategy's own proposals were trained)")
    fitted_on: int = Field(description="Distinct trained networks of the team on the search's dataset and recipe it "
                           "was fitted on (or tried to fit on)")
    ranked_by: str | None = Field(description="How the proposals were ranked (predicted accuracy; pareto: the "
                                  "rank of predicted error, latency and arena)")
    proposed: int = Field(description="Proposals the strategy made (several times children when it ranked)")
    trained: int = Field(description="Children that were trained (children)")
    explored: int = Field(description="Of those, how many were drawn at random among the proposals not ranked best")
    fallback: str | None = Field(description="Why the predictor could not rank (then the strategy's own proposals "
                                 "were trained)")
    summary: str = Field(description="What happened, in one sentence")


class RunOut(Out):
    id: int = Field(description="Run id")
    multiplier: float = Field(description="Multiplier of the search's base_flops")
    flops_threshold: int = Field(description=f"Children above this many {FLOPS_TEXT} are rejected")
    predicted_latency_budget_s: float = Field(description="Predicted latency of a network at the threshold, seconds")
    status: RunStatus = Field(description=spelled(RunStatus))
    generation: int = Field(description="Generations completed")
    best: CandidateOut | None = Field(description="The succeeded or cached candidate with the lowest penalty "
                                      "(pareto: the first by Pareto rank, then crowding distance)")
    candidate_counts: dict[str, int] = Field(description="Candidates per status")
    final: FinalOut | None = Field(description="Final training of the best network (pareto: of the best-ranked "
                                   "front member finally trained; null before it is queued)")
    finals: list[FinalOut] = Field(description="Every final training of the run, the best-ranked first: one "
                                   "(threshold), up to final_front members of the front spread along latency "
                                   "(pareto); empty before they are queued")
    started_from: list[int] | None = Field(description="warm_start: the ids of the team's trained candidates (of "
                                           "earlier searches) the run started from, best first; empty: none "
                                           "qualified, and it started as the search's start says; null: no warm "
                                           "start, or not started yet")
    predictor: list[GenerationPredictorOut] = Field(description="predictor: what the performance predictor did in "
                                                    "each generation, the first first; empty without a predictor")
    error: str | None = Field(description="Why the run failed")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")
