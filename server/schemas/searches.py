"""Bodies of ``/searches``: the search request (CONTRACT §4) and a search as the API answers it.

The training recipe's fields, bounds and defaults are :class:`core.recipe.Recipe`'s; the
search space's ranges are :mod:`search_space.space`'s.
"""

from __future__ import annotations

from datetime import datetime
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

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
from core.request_fields import CHOICES_FROM, PARAMETER_OF
from core.states import SearchStatus, spelled
from search_space.concepts import FIDELITIES, OBJECTIVES, PRECISIONS, REACHES, STARTS, STRATEGIES
from search_space.constraints import DEFAULT_CONSTRAINTS, constraints_problem, in_order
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
from search_space.genome import ACTIVATIONS, STRIDES, Activation
from search_space.space import DEFAULT_SPACE, RANGE_LIMITS, SearchSpace
from server.concepts import (
    ConstraintName,
    ConstraintOut,
    FidelityName,
    FidelityOut,
    ObjectiveName,
    ObjectiveOut,
    PrecisionName,
    PrecisionOut,
    ReachName,
    ReachOut,
    StartName,
    StartOut,
    StrategyName,
    StrategyOut,
    concept_params,
    concept_problems,
    parameter_fields,
    reported_parameter_fields,
    run_strategy,
    strategy_owners,
)
from server.schemas.common import FLOPS_TEXT, Out, Page, StrictIn, document_factory_defaults
from server.schemas.devices import DeviceOut
from server.schemas.runs import RunOut

MAX_GENERATIONS = 1000
MAX_CHILDREN = 256
MAX_MULTIPLIERS = 32
MAX_BASE_FLOPS = 10**13
MAX_CONSTRAINTS = 16



def recipe_text(name: str) -> str | None:
    return Recipe.model_fields[name].description


_RANGE_BOUND = max(high for _, high in RANGE_LIMITS.values())
RangeBound = Annotated[int, Field(strict=True, ge=0, le=_RANGE_BOUND)]
Stride = Annotated[int, Field(strict=True, ge=1, le=2)]
Multiplier = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=MIN_MULTIPLIER, le=MAX_MULTIPLIER)]


class RangeOverride(StrictIn):
    """An integer range of the search space; a part left out keeps the default space's value."""

    low: RangeBound | None = Field(default=None, description="Smallest admissible value")
    high: RangeBound | None = Field(default=None, description="Largest admissible value")
    step: RangeBound | None = Field(default=None, description="How far one mutation moves the value (at least 1)")


def _range_text(name: str) -> str:
    low, high = RANGE_LIMITS[name]
    default = getattr(DEFAULT_SPACE, name)
    return f"within [{low}, {high}]; default {default.low}..{default.high}, step {default.step}"


class SearchSpaceOverrides(StrictIn):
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
    """A search to submit: under objective threshold one run per Flops multiplier, each evolving under its threshold
    (the paper's); under pareto one run that evolves the error–latency–arena front."""

    model_config = ConfigDict(extra="forbid", json_schema_extra=document_factory_defaults)

    dataset: str = Field(description="Name of a dataset from GET /datasets", min_length=1, max_length=64,
                         json_schema_extra={CHOICES_FROM: "/datasets"})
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
        json_schema_extra={CHOICES_FROM: "/devices"},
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
    objective: ObjectiveName = OBJECTIVES.default
    """Described in OpenAPI by the registry (:mod:`server.concepts`); before ``strategy``, which goes with it."""
    strategy: StrategyName = Field(default=STRATEGIES.default, json_schema_extra={PARAMETER_OF: strategy_owners()})
    """Described in OpenAPI by the registry; offered with the objectives under which a request chooses it."""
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
    precision: PrecisionName = PRECISIONS.default
    constraints: list[ConstraintName] = Field(
        default_factory=lambda: list(DEFAULT_CONSTRAINTS), min_length=1, max_length=MAX_CONSTRAINTS,
        description=f"The constraints a child must meet to be trained, distinct, 'latency' among them (default "
        f"all: {', '.join(DEFAULT_CONSTRAINTS)}; [\"latency\"] is the paper's Flops-only search); a child "
        "that breaks one is recorded rejected with the constraint and both figures, never trained")
    predictor: bool = Field(
        default=False, strict=True, description="Each generation proposes several times as many children as it "
        "trains and trains those a performance predictor ranks best (with a share drawn at random, to explore); "
        "the predictor is fitted on the team's own trained candidates of the same dataset and recipe, and every "
        "child it ranked reports predicted_accuracy (default false)")
    start: StartName = STARTS.default
    warm_start: bool = Field(
        default=False, strict=True, description="Each run starts from the team's best trained candidates on the same "
        "dataset that meet its constraints (evolution: the first parent; aging, pareto: the first population) and "
        "records them as started_from; never another team's; not with strategy random (default false)")
    prune: bool = Field(
        default=False, strict=True, description="A child whose learning curve cannot plausibly reach its "
        "generation's best after its first epochs stops early, recorded as pruned with the epochs it trained; it "
        "is never a parent or a best. Fidelity full only: halving already stops children early (default false)")

    @field_validator("constraints")
    @classmethod
    def _valid_constraints(cls, values: list[str]) -> list[str]:
        problem = constraints_problem(values)
        if problem is not None:
            raise ValueError(problem)
        return list(in_order(values))

    @model_validator(mode="after")
    def _strategy_parameters(self) -> _SearchRequestFields:
        problem = concept_problems(self.model_dump(), self.strategy_given)
        if problem is None:
            return self
        loc, message = problem
        if not loc:
            raise ValueError(message)
        raise ValidationError.from_exception_data(type(self).__name__, [InitErrorDetails(  # the field it is of
            type=PydanticCustomError("value_error", "Value error, {reason}", {"reason": message}), loc=loc,
            input=getattr(self, str(loc[0]), None))])

    @property
    def strategy_given(self) -> bool:
        """Whether the request names its strategy (else its objective's default is the one it runs)."""
        return "strategy" in self.model_fields_set

    def run_strategy(self) -> str:
        """The strategy the search's runs propose children by: the request's, or its objective's default."""
        return run_strategy(self.model_dump(), self.strategy_given)

    def strategy_params(self) -> dict[str, int] | None:
        """What the search records of its strategy's, fidelity's and objective's parameters (``None``: they have
        none): ``final_front`` of a pareto search among them."""
        return concept_params(self.model_dump(), self.strategy_given)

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


class SearchProgress(Out):
    """How far a search has got: its children trained (or cached, or failed) and its final trainings ended."""

    children_done: int = Field(description="Children of every run that are trained, cached or failed")
    children_planned: int = Field(description="Children the search trains at most: runs × generations × children")
    finals_done: int = Field(description="Final trainings that have ended (succeeded, failed or cancelled)")
    finals_planned: int = Field(description="Final trainings the search holds: one per run (threshold), or "
                                "final_front, or as many as the front had members once they are queued (pareto)")


class TrainingBudget(Out):
    """The training a search's children have cost so far (cached children cost nothing; final trainings apart)."""

    children_trained: int = Field(description="Children a worker trained to a result")
    images_trained: int = Field(description="Training crops × epochs over those children (images × epochs)")
    train_seconds: float = Field(description="Their training time summed, worker seconds (one torch thread each: "
                                 "CPU seconds)")


class _SearchSummaryFields(Out):
    """A search as listed: its request, resolved, its status, progress and training budget.

    Every registered strategy's, fidelity's and objective's parameter is a field too (``population``,
    ``sample_size``, ``eta``, ``final_front``, ...: :func:`server.concepts.reported_parameter_fields`), the value the
    search ran with or ``null``.
    """

    id: int = Field(description="Search id")
    status: SearchStatus = Field(description=spelled(SearchStatus))
    status_reason: str | None = Field(description="Why the search ended as it did")
    dataset: str = Field(description="Dataset name")
    objective: ObjectiveOut
    strategy: StrategyOut
    mutation: ReachOut
    fidelity: FidelityOut
    rung_epochs: list[int] = Field(description="The epochs each rung trains a child up to (one rung, the recipe's "
                                   "epochs, under full fidelity)")
    inherit: bool = Field(description="Whether children start from their parent's trained weights")
    budget: TrainingBudget = Field(description="The training its children have cost so far")
    measure_on_board: bool = Field(description="Whether final models are measured on the team's board")
    precision: PrecisionOut
    predictor: bool = Field(description="Whether a performance predictor chose which proposed children train")
    start: StartOut
    warm_start: bool = Field(description="Whether runs started from the team's best trained candidates")
    prune: bool = Field(description="Whether children whose learning curve could not reach the best stopped early")
    simulated: bool = Field(description="Whether any of its results was made up by a simulated trainer "
                            "(AFFNAS_TRAINER=simulated, for benchmarks of the orchestration only): its scores are not "
                            "real, and it ends without final trainings")
    constraints: list[ConstraintOut] = Field(description="What a child had to meet to be trained, in the order "
                                             "they are checked")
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
    epochs: int = Field(description=recipe_text("epochs"))
    seed: int = Field(description=recipe_text("seed"))
    batch_size: int = Field(description=recipe_text("batch_size"))
    lr: float = Field(description=recipe_text("lr"))
    patience: int = Field(description=recipe_text("patience"))
    penalty: Penalty = Field(description=recipe_text("penalty"))
    recipe: Recipe = Field(description="The full training recipe the workers use")
    search_space: dict[str, Any] = Field(description="The resolved search space")
    progress: SearchProgress = Field(description="Children and final trainings done, against those planned")
    created_at: datetime = Field(description="UTC")
    started_at: datetime | None = Field(description="UTC")
    finished_at: datetime | None = Field(description="UTC")


if TYPE_CHECKING:
    SearchSummary = _SearchSummaryFields
else:  # a field per registered parameter, as the request has
    SearchSummary = create_model("SearchSummary", __base__=_SearchSummaryFields,
                                 __doc__=_SearchSummaryFields.__doc__, __module__=__name__,
                                 **reported_parameter_fields())


class SearchOut(SearchSummary):
    device_profile: DeviceOut = Field(description="The device profile the search's latencies and limits are of")
    runs: list[RunOut] = Field(description="One per multiplier, in the order submitted (threshold), or the one run "
                               "under the largest multiplier (pareto)")


SearchPage = Page[SearchSummary]
"""The pages the API answers with (parametrized once: pydantic would build the class again on every use)."""
