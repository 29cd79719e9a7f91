"""Bodies of ``/searches/{id}/candidates``: a candidate, its page, its columns and its detail.

A child's scores are described as :class:`core.results.EvaluationResult` describes them.
"""

from __future__ import annotations

from datetime import datetime

from pydantic import Field

from core.results import EpochRecord, EvaluationResult, ValAccuracy
from core.states import CandidateStatus, spelled
from server.schemas.common import FLOPS_TEXT, GenomeJSON, Out, Page, Progress
from server.schemas.devices import DeviceOut


def result_text(name: str) -> str | None:
    return EvaluationResult.model_fields[name].description


class JudgedBy(Out):
    """The device profile and Flops threshold a candidate was judged against when its generation was spawned."""

    device: str = Field(description="Name of the device profile its predicted latency and fit are of")
    flops_threshold: int = Field(description=f"Its run's threshold, {FLOPS_TEXT}: a child above it is rejected")


class Inherited(Out):
    """What a child of an ``inherit`` search took from its parent's trained weights."""

    parent_candidate_id: int = Field(description="The candidate whose trained weights it started from")
    tensors: int = Field(description="Tensors (weights and batch-norm statistics) copied from the parent")
    tensors_total: int = Field(description="Tensors of its network")
    params: int = Field(description="Trainable parameters copied from the parent (count)")
    params_total: int = Field(description="Trainable parameters of its network (count)")
    fresh_layers: list[str] = Field(description="Layers (module paths) with a freshly initialised tensor")


class CandidateOut(Out):
    id: int = Field(description="Candidate id")
    run: int = Field(description="Id of the run (multiplier) the candidate belongs to")
    generation: int = Field(description="Generation index, 1-based")
    slot: int | None = Field(description="Child slot 0..children-1 in its generation; null for rejected children")
    genome: GenomeJSON = Field(description="The genome (CONTRACT §1)")
    canonical: str = Field(description="Canonical string form of the genome")
    hash: str = Field(description="16-hex-digit hash of the canonical form")
    status: CandidateStatus = Field(description=f"{spelled(CandidateStatus)}: rejected broke one of the search's "
                                    "constraints (never trained; see rejection_reason), cached reuses the result of "
                                    "an identical genome")
    mutation: str | None = Field(description="What the mutation R_m changed in the parent")
    flops: int = Field(description=FLOPS_TEXT)
    params: int = Field(description="Trainable parameters (count)")
    predicted_latency_s: float = Field(description="Predicted inference latency on the search's device, seconds")
    flash_bytes: int = Field(description="Float32 weights, bytes")
    peak_ram_bytes: int = Field(description="Peak float32 activation memory during inference, bytes")
    predicted_arena_bytes: int | None = Field(description="TensorFlow Lite Micro's arena predicted at the search's "
                                              "precision, bytes (null: recorded before it was predicted)")
    predicted_tflite_bytes: int | None = Field(description="The .tflite file predicted at the search's precision, "
                                               "bytes (null: recorded before it was predicted)")
    fits_device: bool = Field(description="Whether it runs on the search's device: the predicted arena in SRAM and "
                              "the predicted .tflite in flash, at the search's precision (a candidate recorded "
                              "before those were predicted: float32 peak activations and weights)")
    judged_by: JudgedBy | None = Field(description="The device profile and Flops threshold that judged it "
                                       "(null when they were not recorded)")
    rejection_reason: str | None = Field(description="Why a rejected child was never trained: the constraint it "
                                         "broke and both figures, e.g. 'flops_over_threshold: 14000000 > 13400000 "
                                         "flops' or 'sram: 1,108,480 > 327,680 bytes (fp32 arena)'")
    val_accuracy: ValAccuracy | None = Field(
        description="Per-class pixel accuracy on the validation split (null until trained, or when a class is "
        "absent from the validation split)"
    )
    val_miou: float | None = Field(description=result_text("val_miou"))
    val_loss: float | None = Field(description=result_text("val_loss"))
    penalty: float | None = Field(description=result_text("penalty"))
    epochs_run: int | None = Field(description=result_text("epochs_run"))
    train_seconds: float | None = Field(description=result_text("train_seconds"))
    rung: int | None = Field(description="halving: its rung, 0 first (null under full fidelity)")
    epochs_target: int | None = Field(description="The epochs in all its (last) training job trains up to: its "
                                      "rung's under halving (null: the recipe's)")
    fully_trained: bool = Field(description="Whether its result stands for the recipe's whole training (false: a "
                                "halving child at a lower rung, which may not be the parent or the best)")
    inherited: Inherited | None = Field(description="What it took from its parent's trained weights (inherit; "
                                        "null: fresh weights)")
    predicted_accuracy: float | None = Field(description="The mean validation accuracy the search's performance "
                                             "predictor expected before it trained (null: no predictor ranked it)")
    proxies: dict[str, float | None] | None = Field(
        description="Zero-cost proxies of its untrained network, scored on one training batch before it trained, by "
                    "name: synflow and naswot (a null score: that proxy failed; null: not computed)")
    pruned: bool = Field(description="Whether its training stopped early because its learning curve could not "
                         "plausibly reach its generation's best (prune); its result is then of epochs_run epochs")
    prune_reason: str | None = Field(description="Why it was pruned: its accuracy, the epochs it trained and the "
                                     "best it could not reach")
    simulated: bool = Field(description="Whether its result was made up by a simulated trainer (AFFNAS_TRAINER="
                            "simulated, for benchmarks of the orchestration only) instead of trained: not a real score")
    worker: str | None = Field(description="Name of the worker that trained it")
    progress: Progress | None = Field(description="Training progress while running")
    cached_from: int | None = Field(description="Id of the candidate whose result a cached child reuses")
    error: str | None = Field(description="Why training failed")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")
    heartbeat_at: datetime | None = Field(description="UTC, last sign of life of the training job")


MAX_COLUMN_POINTS = 10_000
"""The most candidates a columns answer holds in full: the size the dashboard was measured with (BENCHMARKS.md:
83 ms for the answer, the page drawn in 1.7 s); past it the answer is a sample (:mod:`server.store.columns`)."""


class CandidateColumns(Out):
    """A search's candidates, one list per field (index i of every list is one candidate), for plotting: every one,
    or for a search of more than MAX_COLUMN_POINTS a sample that keeps what the charts single out (see ``total``)."""

    id: list[int] = Field(description="Candidate ids, ascending")
    run: list[int] = Field(description="Run id of each candidate")
    generation: list[int] = Field(description="Generation of each candidate, 1-based")
    status: list[CandidateStatus] = Field(description="Status of each candidate")
    flops: list[int] = Field(description=FLOPS_TEXT)
    predicted_latency_s: list[float] = Field(description="Predicted latency on the search's device, seconds")
    val_accuracy_mean: list[float | None] = Field(description="Mean per-class validation accuracy (null untrained)")
    penalty: list[float | None] = Field(description="Selection penalty (null untrained)")
    fits_device: list[bool] = Field(description="Whether each network fits the device's SRAM and flash at the "
                                    "search's precision (as a candidate's fits_device)")
    canonical: list[str] = Field(description="Canonical string of each genome")
    total: int = Field(description=f"Candidates of the search. Up to {MAX_COLUMN_POINTS:,} the lists hold every one; "
                       "past that an even sample by id, every candidate on the accuracy–latency front of the "
                       "succeeded ones and each run's most accurate ranked candidate of each generation, in id order")


class ResolvedBlockOut(Out):
    """One block as built: its channels and spatial sizes."""

    index: int = Field(description="Block index, 0 first")
    in_channels: int = Field(description="Input channels")
    expand_filters: int = Field(description="Channels of the expansion")
    out_channels: int = Field(description="Output channels")
    kernel_size: int = Field(description="Depthwise kernel side, pixels")
    stride: int = Field(description="Depthwise stride")
    activation: str = Field(description="Activation")
    in_size: int = Field(description="Side of the block's input, pixels")
    out_size: int = Field(description="Side of the block's output, pixels")
    residual: bool = Field(description="Whether an identity shortcut adds the input to the output")


class NetworkOut(Out):
    """A genome resolved into the network it builds, with the LR-ASPP head's two taps."""

    input_size: int = Field(description="Side of the square RGB input, pixels")
    head_filters: int = Field(description="Width of the LR-ASPP head")
    low_tap: int = Field(description="Index of the block whose output is the head's low tap (1/2 resolution)")
    high_tap: int = Field(description="Index of the block whose output is the head's high tap (the last)")
    mask_size: int = Field(description="Side of the output logits, pixels")
    blocks: list[ResolvedBlockOut] = Field(description="The blocks, input first")


class CandidateDetail(CandidateOut):
    """One candidate with what its page shows: its parent, learning curve, network and the device's limits."""

    parent: int | None = Field(description="Id of the candidate it was mutated from (null: the start genome)")
    parent_canonical: str = Field(description="Canonical string of the parent genome")
    history: list[EpochRecord] = Field(description="Its learning curve, one record per epoch trained")
    network: NetworkOut = Field(description="The network its genome builds")
    device: DeviceOut = Field(description="The search's device profile")


CandidatePage = Page[CandidateOut]
