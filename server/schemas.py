"""Request and response bodies of the HTTP API (CONTRACT §4), with units in every description.

The training recipe's fields, bounds and defaults are :class:`core.recipe.Recipe`'s; a
child's scores are described as :class:`core.results.EvaluationResult` describes them;
statuses are the enums of :mod:`core.states`; the genome is :class:`search_space.genome.Genome`.
"""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any, Generic, Literal, TypeVar

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    GetJsonSchemaHandler,
    StrictBool,
    TypeAdapter,
    create_model,
    field_validator,
    model_validator,
)
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import core_schema

from core.artifacts import Precision
from core.recipe import (
    DEFAULT_RECIPE,
    BatchSize,
    Epochs,
    FinalEpochs,
    LearningRate,
    Patience,
    Penalty,
    PenaltyName,
    Recipe,
    Seed,
)
from core.results import EpochRecord, EvaluationResult, ValAccuracy
from core.states import (
    CandidateStatus,
    FinalStatus,
    MeasurementStatus,
    RunStatus,
    SearchStatus,
    TFLiteStatus,
    spelled,
)
from search_space.concepts import FIDELITIES, REACHES, STRATEGIES
from search_space.devices import (
    BASE_FLOPS,
    BASE_LATENCY_S,
    DEFAULT_DEVICE,
    MAX_MULTIPLIER,
    MIN_MULTIPLIER,
    PAPER_MULTIPLIERS,
    DeviceProfile,
    default_base_flops,
)
from search_space.genome import ACTIVATIONS, STRIDES, Activation, Genome
from search_space.space import DEFAULT_SPACE, RANGE_LIMITS, SearchSpace
from server.concepts import (
    FidelityName,
    FidelityOut,
    ReachName,
    ReachOut,
    StrategyName,
    StrategyOut,
    concept_params,
    concept_problems,
    parameter_fields,
)

MAX_GENERATIONS = 1000
MAX_CHILDREN = 256
MAX_MULTIPLIERS = 32
MAX_BASE_FLOPS = 10**13


FLOPS_TEXT = "Flops (2 × MAC of every convolution)"
T = TypeVar("T")


def _recipe_text(name: str) -> str | None:
    return Recipe.model_fields[name].description


def _result_text(name: str) -> str | None:
    return EvaluationResult.model_fields[name].description


class _Out(BaseModel):
    model_config = ConfigDict(frozen=True)


class _DocumentedAsGenome:
    """Annotation: documents a field as :class:`search_space.genome.Genome` (and its ``Block``s) in OpenAPI.

    A stored genome is handed through as the JSON it was stored as: it was validated when
    its candidate was created, and building a ``Genome`` for every candidate of a page would
    cost milliseconds per answer for nothing.
    """

    _GENOME = TypeAdapter(Genome).core_schema
    _REFERENCE = core_schema.definitions_schema(core_schema.definition_reference_schema(_GENOME["ref"]), [_GENOME])

    def __get_pydantic_json_schema__(
        self, schema: core_schema.CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        return handler(self._REFERENCE)


GenomeJSON = Annotated[dict[str, Any], _DocumentedAsGenome()]
"""A genome in its JSON form (CONTRACT §1), documented as the ``Genome`` schema."""


# -- requests -----------------------------------------------------------------------------
class _StrictIn(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


_RANGE_BOUND = max(high for _, high in RANGE_LIMITS.values())
RangeBound = Annotated[int, Field(strict=True, ge=0, le=_RANGE_BOUND)]
Stride = Annotated[int, Field(strict=True, ge=1, le=2)]
Multiplier = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=MIN_MULTIPLIER, le=MAX_MULTIPLIER)]


class RangeOverride(_StrictIn):
    """An integer range of the search space; a part left out keeps the default space's value."""

    low: RangeBound | None = Field(default=None, description="Smallest admissible value")
    high: RangeBound | None = Field(default=None, description="Largest admissible value")
    step: RangeBound | None = Field(default=None, description="How far one mutation moves the value (at least 1)")


def _range_text(name: str) -> str:
    low, high = RANGE_LIMITS[name]
    default = getattr(DEFAULT_SPACE, name)
    return f"within [{low}, {high}]; default {default.low}..{default.high}, step {default.step}"


class SearchSpaceOverrides(_StrictIn):
    """Fields of the default search space to replace; the result must lie within the genome's structural limits."""

    input_size: RangeOverride | None = Field(
        default=None, description=f"Input side, pixels, {_range_text('input_size')}")
    num_blocks: RangeOverride | None = Field(default=None, description=f"Backbone blocks, {_range_text('num_blocks')}")
    kernel_size: RangeOverride | None = Field(
        default=None, description=f"Depthwise kernel side, pixels, {_range_text('kernel_size')}")
    expand_filters: RangeOverride | None = Field(
        default=None, description=f"Channels of a block's expansion, {_range_text('expand_filters')}")
    filters: RangeOverride | None = Field(
        default=None, description=f"Output channels of a block, {_range_text('filters')}")
    head_filters: RangeOverride | None = Field(
        default=None, description=f"Width of the LR-ASPP head, {_range_text('head_filters')}")
    strides: list[Stride] | None = Field(
        default=None, min_length=1, max_length=len(STRIDES),
        description="Depthwise strides a block may have: distinct values of 1 and 2, 2 included",
    )
    activations: list[Activation] | None = Field(
        default=None, min_length=1, max_length=len(ACTIVATIONS), description="Activations a block may use, distinct",
    )
    even_input_size: StrictBool | None = Field(default=None, description="Whether input sizes must be even")

    @model_validator(mode="after")
    def _a_valid_space(self) -> SearchSpaceOverrides:
        self.resolve()  # raises ValueError naming the field
        return self

    def resolve(self) -> SearchSpace:
        """The default search space with these fields replaced."""
        return SearchSpace.from_overrides(self.model_dump(exclude_none=True))


class _SearchRequestFields(BaseModel):
    """A search to submit: one run per Flops multiplier, each a (1, λ) evolution under its threshold."""

    model_config = ConfigDict(extra="forbid")

    dataset: str = Field(description="Name of a dataset from GET /datasets", min_length=1, max_length=64)
    flops_multipliers: list[Multiplier] = Field(
        default_factory=lambda: list(PAPER_MULTIPLIERS),
        min_length=1,
        max_length=MAX_MULTIPLIERS,
        description=f"Multipliers of base_flops, one run each, each in [{MIN_MULTIPLIER}, {MAX_MULTIPLIER}], "
        "no duplicates (default: the paper's seven)",
    )
    generations: int = Field(ge=1, le=MAX_GENERATIONS, strict=True, description="Generations per run")
    children: int = Field(ge=1, le=MAX_CHILDREN, strict=True, description="Children (λ) per generation")
    epochs: Epochs
    seed: Seed = DEFAULT_RECIPE.seed
    base_flops: int | None = Field(
        default=None, ge=1, le=MAX_BASE_FLOPS, strict=True,
        description=f"{FLOPS_TEXT} of multiplier 1 (default: the most the device runs within {BASE_LATENCY_S} s "
        f"by its latency model, about 1 s: {BASE_FLOPS:,} on the STM32F746G-DISCO)",
    )
    device: str = Field(
        default=DEFAULT_DEVICE, min_length=1, max_length=64,
        description="Name of a device profile from GET /devices (a built-in or one of the team's own): its latency "
        "model and memories judge every candidate (default: the STM32F746G-DISCO of the paper's eq. 4)",
    )
    search_space: SearchSpaceOverrides | None = Field(
        default=None,
        description='Overrides of the default search space, e.g. {"input_size": {"low": 40, "high": 48}}'
    )
    batch_size: BatchSize = DEFAULT_RECIPE.batch_size
    lr: LearningRate = DEFAULT_RECIPE.lr
    patience: Patience = DEFAULT_RECIPE.patience
    penalty: PenaltyName = DEFAULT_RECIPE.penalty
    final_epochs: FinalEpochs = DEFAULT_RECIPE.final_epochs
    strategy: StrategyName = STRATEGIES.default
    """Described in OpenAPI by the registry (:mod:`server.concepts`)."""
    mutation: ReachName = REACHES.default
    fidelity: FidelityName = FIDELITIES.default
    inherit: bool = Field(
        default=False, strict=True, description="Children start from their parent's trained weights for every "
        "tensor whose shape the mutation left unchanged, the rest freshly initialised (evolution and aging; "
        "final training still starts from scratch; default false)")
    measure_on_board: bool = Field(
        default=False, strict=True,
        description="Measure each final model's fp32 and int8 .tflite on the team's board: a measure job per file "
        "on the board queue, taken by `affnas board-agent --command CMD` (default false)")

    @model_validator(mode="after")
    def _strategy_parameters(self) -> _SearchRequestFields:
        problem = concept_problems(self.model_dump())
        if problem is not None:
            raise ValueError(problem)
        return self

    def strategy_params(self) -> dict[str, int] | None:
        """What the search records of its strategy's and fidelity's parameters (``None``: they have none)."""
        return concept_params(self.model_dump())

    @field_validator("flops_multipliers")
    @classmethod
    def _distinct_multipliers(cls, values: list[float]) -> list[float]:
        duplicates = sorted({v for v in values if values.count(v) > 1})
        if duplicates:
            raise ValueError(f"duplicate multipliers: {duplicates}")
        return values

    def resolved_space(self) -> SearchSpace:
        return self.search_space.resolve() if self.search_space is not None else DEFAULT_SPACE

    def base_flops_on(self, device: DeviceProfile) -> int:
        """The base threshold of the search on ``device``: the one given, else the device's default.

        Raises ``ValueError`` naming ``base_flops`` when the device's latency model gives none
        (see :func:`search_space.devices.default_base_flops`).
        """
        return self.base_flops if self.base_flops is not None else default_base_flops(device)

    def recipe(self) -> Recipe:
        """The training recipe of the request (``val_fraction`` is the same for every search)."""
        return Recipe(epochs=self.epochs, batch_size=self.batch_size, lr=self.lr, patience=self.patience,
                      penalty=self.penalty, seed=self.seed, final_epochs=self.final_epochs)


if TYPE_CHECKING:
    SearchRequest = _SearchRequestFields
else:  # a field per registered strategy's and fidelity's parameter (population, sample_size, eta, ...)
    SearchRequest = create_model("SearchRequest", __base__=_SearchRequestFields, __doc__=_SearchRequestFields.__doc__,
                                 __module__=__name__, **parameter_fields())


# -- responses ----------------------------------------------------------------------------
class Page(_Out, Generic[T]):
    items: list[T] = Field(description="This page's items")
    total: int = Field(description="Items matching the query, over all pages")
    limit: int = Field(description="Page size asked for")
    offset: int = Field(description="Items skipped before this page")


class Progress(_Out):
    epoch: int = Field(description="Epochs completed so far")
    loss: float | None = Field(description="Training loss of the last epoch (cross-entropy)")


class JudgedBy(_Out):
    """The device profile and Flops threshold a candidate was judged against when its generation was spawned."""

    device: str = Field(description="Name of the device profile its predicted latency and fit are of")
    flops_threshold: int = Field(description=f"Its run's threshold, {FLOPS_TEXT}: a child above it is rejected")


class Inherited(_Out):
    """What a child of an ``inherit`` search took from its parent's trained weights."""

    parent_candidate_id: int = Field(description="The candidate whose trained weights it started from")
    tensors: int = Field(description="Tensors (weights and batch-norm statistics) copied from the parent")
    tensors_total: int = Field(description="Tensors of its network")
    params: int = Field(description="Trainable parameters copied from the parent (count)")
    params_total: int = Field(description="Trainable parameters of its network (count)")
    fresh_layers: list[str] = Field(description="Layers (module paths) with a freshly initialised tensor")


class CandidateOut(_Out):
    id: int = Field(description="Candidate id")
    run: int = Field(description="Id of the run (multiplier) the candidate belongs to")
    generation: int = Field(description="Generation index, 1-based")
    slot: int | None = Field(description="Child slot 0..children-1 in its generation; null for rejected children")
    genome: GenomeJSON = Field(description="The genome (CONTRACT §1)")
    canonical: str = Field(description="Canonical string form of the genome")
    hash: str = Field(description="16-hex-digit hash of the canonical form")
    status: CandidateStatus = Field(description=f"{spelled(CandidateStatus)}: rejected is over the Flops threshold "
                                    "(never trained), cached reuses the result of an identical genome")
    mutation: str | None = Field(description="What the mutation R_m changed in the parent")
    flops: int = Field(description=FLOPS_TEXT)
    params: int = Field(description="Trainable parameters (count)")
    predicted_latency_s: float = Field(description="Predicted inference latency on the search's device, seconds")
    flash_bytes: int = Field(description="Float32 weights, bytes")
    peak_ram_bytes: int = Field(description="Peak float32 activation memory during inference, bytes")
    fits_device: bool = Field(description="Whether weights fit in flash and peak activations in SRAM")
    judged_by: JudgedBy | None = Field(description="The device profile and Flops threshold that judged it "
                                       "(null when they were not recorded)")
    rejection_reason: str | None = Field(description="Why a rejected child was never trained")
    val_accuracy: ValAccuracy | None = Field(
        description="Per-class pixel accuracy on the validation split (null until trained, or when a class is "
        "absent from the validation split)"
    )
    val_miou: float | None = Field(description=_result_text("val_miou"))
    val_loss: float | None = Field(description=_result_text("val_loss"))
    penalty: float | None = Field(description=_result_text("penalty"))
    epochs_run: int | None = Field(description=_result_text("epochs_run"))
    train_seconds: float | None = Field(description=_result_text("train_seconds"))
    rung: int | None = Field(description="halving: its rung, 0 first (null under full fidelity)")
    epochs_target: int | None = Field(description="The epochs in all its (last) training job trains up to: its "
                                      "rung's under halving (null: the recipe's)")
    fully_trained: bool = Field(description="Whether its result stands for the recipe's whole training (false: a "
                                "halving child at a lower rung, which may not be the parent or the best)")
    inherited: Inherited | None = Field(description="What it took from its parent's trained weights (inherit; "
                                        "null: fresh weights)")
    worker: str | None = Field(description="Name of the worker that trained it")
    progress: Progress | None = Field(description="Training progress while running")
    cached_from: int | None = Field(description="Id of the candidate whose result a cached child reuses")
    error: str | None = Field(description="Why training failed")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")
    heartbeat_at: datetime | None = Field(description="UTC, last sign of life of the training job")


class Artifacts(_Out):
    onnx: str = Field(description="URL of the ONNX network")
    overlay: str = Field(description="URL of the PNG of predicted affordances over test images")
    metrics: str = Field(description="URL of the test metrics JSON")
    weights: str = Field(description="URL of the PyTorch state dict")
    tflite: str | None = Field(default=None, description="URL of the float32 TensorFlow Lite network (null when the "
                               "worker could not export it: see the final model's tflite_status)")
    tflite_int8: str | None = Field(default=None, description="URL of the full-integer int8 TensorFlow Lite network "
                                    "(null when the worker could not export it)")


class MeasuredFigures(_Out):
    arena_bytes: int = Field(description="Arena TensorFlow Lite Micro allocated to run the model (its RAM), bytes")
    flash_bytes: int = Field(description="Size of the .tflite file (what it takes in flash), bytes")


class Measured(_Out):
    """What TensorFlow Lite Micro allocated for the final model's two .tflite files, run on every test crop."""

    fp32: MeasuredFigures = Field(description="The float32 .tflite")
    int8: MeasuredFigures = Field(description="The full-integer int8 .tflite")


class PredictedFigures(_Out):
    peak_ram_bytes: int = Field(description="Predicted peak float32 activation memory (CONTRACT §2), bytes")
    flash_bytes: int = Field(description="Predicted float32 weights, 4 x params, bytes")
    fp32_arena_bytes: int | None = Field(default=None, description="Predicted TensorFlow Lite Micro arena of the "
                                         "float32 model (search_space.cost.predicted_arena_bytes), bytes")
    int8_arena_bytes: int | None = Field(default=None, description="Predicted TensorFlow Lite Micro arena of the "
                                         "int8 model, bytes")


class FinalFits(_Out):
    """Whether each .tflite fits the search's device, on the measured figures: arena in SRAM, file in flash."""

    fp32: bool = Field(description="The float32 model fits")
    int8: bool = Field(description="The int8 model fits")


class BoardMeasurementOut(_Out):
    id: int = Field(description="Measurement id")
    run: int = Field(description="Id of the run whose final model was measured")
    precision: Precision = Field(description="Which .tflite of the final model")
    flops: int = Field(description=f"The network's {FLOPS_TEXT}")
    status: MeasurementStatus = Field(description=spelled(MeasurementStatus))
    agent: str | None = Field(description="The board agent that took it")
    latency_s: float | None = Field(description="Latency the board command measured, seconds")
    ram_bytes: int | None = Field(description="RAM the board command measured, bytes")
    flash_bytes: int | None = Field(description="Flash the board command measured, bytes")
    error: str | None = Field(description="Why the measurement failed (exit status, timeout, or output)")
    stderr: str | None = Field(description="The end of the board command's standard error")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")


class FinalOut(_Out):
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


class RunOut(_Out):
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


class DeviceOut(_Out):
    name: str = Field(description="Device profile name")
    seconds_per_mflop: float = Field(description="Slope of the Flops → latency model, seconds per MFlop")
    intercept_s: float = Field(description="Fixed cost of an inference, seconds")
    sram_bytes: int = Field(description="SRAM for activations, bytes")
    flash_bytes: int = Field(description="Flash for weights, bytes")


class SearchProgress(_Out):
    """How far a search has got: its children trained (or cached, or failed) and its final trainings ended."""

    children_done: int = Field(description="Children of every run that are trained, cached or failed")
    children_planned: int = Field(description="Children the search trains at most: runs × generations × children")
    finals_done: int = Field(description="Final trainings that have ended (succeeded, failed or cancelled)")
    finals_planned: int = Field(description="Final trainings the search holds: one per run")


class TrainingBudget(_Out):
    """The training a search's children have cost so far (cached children cost nothing; final trainings apart)."""

    children_trained: int = Field(description="Children a worker trained to a result")
    images_trained: int = Field(description="Training crops × epochs over those children (images × epochs)")
    train_seconds: float = Field(description="Their training time summed, worker seconds (one torch thread each: "
                                 "CPU seconds)")


class SearchSummary(_Out):
    id: int = Field(description="Search id")
    status: SearchStatus = Field(description=spelled(SearchStatus))
    status_reason: str | None = Field(description="Why the search ended as it did")
    dataset: str = Field(description="Dataset name")
    strategy: StrategyOut
    mutation: ReachOut
    fidelity: FidelityOut
    eta: int | None = Field(description="halving: the share 1/eta of a rung's children that go on")
    rung_epochs: list[int] = Field(description="The epochs each rung trains a child up to (one rung, the recipe's "
                                   "epochs, under full fidelity)")
    inherit: bool = Field(description="Whether children start from their parent's trained weights")
    population: int | None = Field(description="aging: the population P (the most recent trained children)")
    sample_size: int | None = Field(description="aging: the tournament sample S")
    budget: TrainingBudget = Field(description="The training its children have cost so far")
    measure_on_board: bool = Field(description="Whether final models are measured on the team's board")
    dataset_snapshot: str | None = Field(description=(
        "Fingerprint (sha256 hex) of the dataset's files as the API saw them at submission (synthetic: of its "
        "generator's version and options); every worker checks its own copy against it before it trains and "
        "fails the job with the reason on a mismatch. null: not recorded (an older search, or the API could not "
        "list the dataset's files), not checked"))
    device: str = Field(description="Device profile name")
    flops_multipliers: list[float] = Field(description="Multipliers of base_flops, one run each")
    base_flops: int = Field(description=f"{FLOPS_TEXT} of multiplier 1")
    generations: int = Field(description="Generations per run")
    children: int = Field(description="Children (λ) per generation")
    epochs: int = Field(description=_recipe_text("epochs"))
    seed: int = Field(description=_recipe_text("seed"))
    batch_size: int = Field(description=_recipe_text("batch_size"))
    lr: float = Field(description=_recipe_text("lr"))
    patience: int = Field(description=_recipe_text("patience"))
    penalty: Penalty = Field(description=_recipe_text("penalty"))
    recipe: Recipe = Field(description="The full training recipe the workers use")
    search_space: dict[str, Any] = Field(description="The resolved search space")
    progress: SearchProgress = Field(description="Children and final trainings done, against those planned")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")


class SearchOut(SearchSummary):
    device_profile: DeviceOut = Field(description="The device profile the search's latencies and limits are of")
    runs: list[RunOut] = Field(description="One per multiplier, in the order submitted")


class CandidateColumns(_Out):
    """Every candidate of a search, one list per field (index i of every list is one candidate), for plotting."""

    id: list[int] = Field(description="Candidate ids, ascending")
    run: list[int] = Field(description="Run id of each candidate")
    generation: list[int] = Field(description="Generation of each candidate, 1-based")
    status: list[CandidateStatus] = Field(description="Status of each candidate")
    flops: list[int] = Field(description=FLOPS_TEXT)
    predicted_latency_s: list[float] = Field(description="Predicted latency on the search's device, seconds")
    val_accuracy_mean: list[float | None] = Field(description="Mean per-class validation accuracy (null untrained)")
    penalty: list[float | None] = Field(description="Selection penalty (null untrained)")
    fits_device: list[bool] = Field(description="Whether each network fits the device's SRAM and flash")
    canonical: list[str] = Field(description="Canonical string of each genome")


class ResolvedBlockOut(_Out):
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


class NetworkOut(_Out):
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
SearchPage = Page[SearchSummary]
"""The pages the API answers with (parametrized once: pydantic would build the class again on every use)."""


class DatasetCounts(_Out):
    images: int = Field(description="Source images (files), every split together")
    train: int = Field(description="Object crops (images) in the training split, with the default recipe's "
                                   "validation hold-out (seed 0, val_fraction 0.15; a search's seed moves a few)")
    val: int = Field(description="Object crops (images) in the validation split, with the default recipe's hold-out")
    test: int = Field(description="Object crops (images) in the test split (fixed by the dataset)")


class ClassBalance(_Out):
    background: float = Field(description="Fraction (0 to 1) of all mask pixels that are background")
    grasp: float = Field(description="Fraction (0 to 1) of all mask pixels that are grasp")
    dont_grasp: float = Field(description="Fraction (0 to 1) of all mask pixels that are dont_grasp")


class DatasetOut(_Out):
    name: str = Field(description="Name a search request gives as dataset")
    kind: str = Field(description="synthetic, umd, iit_aff or folder")
    path: str | None = Field(description="Root directory of the files (null for synthetic)")
    options: dict[str, Any] = Field(description="Loader options of the manifest")
    private: bool = Field(description="True for a dataset your team uploaded: no other team lists or uses it")
    counts: DatasetCounts | None = Field(
        description="Images and object crops per split (null: never measured, e.g. a dataset "
                                  "registered without --check)")
    class_balance: ClassBalance | None = Field(
        description="Fractions of mask pixels per class, over every mask at full resolution "
                                  "(null: not measured; the synthetic generator's is not)")


class TeamOut(_Out):
    id: int = Field(description="Team id")
    name: str = Field(description="Team name")


class HealthOut(_Out):
    status: Literal["ok", "degraded"] = Field(description="ok when the database and the queue both answer")
    database: str = Field(description="ok, or the error reaching it")
    queue: str = Field(description="ok, or the error reaching it")


class ErrorOut(_Out):
    detail: str = Field(description="What is wrong")
