"""A run as the API answers it, with its final model: artifacts, measured and predicted figures."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import Field

from core.states import FinalStatus, RunStatus, TFLiteStatus, spelled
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
    """Whether each .tflite fits the search's device, on the measured figures: arena in SRAM, file in flash."""

    fp32: bool = Field(description="The float32 model fits")
    int8: bool = Field(description="The int8 model fits")


class FinalOut(Out):
    """Final training of the run's best network; metrics and artifacts only once succeeded."""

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
                                          "measured figures (null without them)")
    board: list[BoardMeasurementOut] = Field(default_factory=list, description="Its measurements on the team's "
                                             "board (searches with measure_on_board)")
    progress: Progress | None = Field(description="Training progress while running")
    error: str | None = Field(description="Why the final training failed")
    finished_at: datetime | None = Field(description="UTC")


class RunOut(Out):
    id: int = Field(description="Run id")
    multiplier: float = Field(description="Multiplier of the search's base_flops")
    flops_threshold: int = Field(description=f"Children above this many {FLOPS_TEXT} are rejected")
    predicted_latency_budget_s: float = Field(description="Predicted latency of a network at the threshold, seconds")
    status: RunStatus = Field(description=spelled(RunStatus))
    generation: int = Field(description="Generations completed")
    best: CandidateOut | None = Field(description="The succeeded or cached candidate with the lowest penalty")
    candidate_counts: dict[str, int] = Field(description="Candidates per status")
    final: FinalOut | None = Field(description="Final training of the best network (null before it is queued)")
    error: str | None = Field(description="Why the run failed")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")
