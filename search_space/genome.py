"""The genome: a frozen, validated description of one candidate network.

The JSON form is the external contract (CONTRACT §1)::

    {"input_size": 46, "head_filters": 10,
     "blocks": [{"expand_filters": 10, "kernel_size": 2, "stride": 2,
                 "activation": "hard_swish", "filters": 20}, ...]}

Validation here is *structural*: a genome is valid when the network it describes can
be built (positive sizes, a known activation, stride 1 or 2, at least two stride-2
blocks so that the head's low tap exists). Whether a valid genome lies inside a given
search space's bounds is a separate question answered by :func:`search_space.space.in_search_space`.

Every genome has one canonical string form (``i46_h10/e10_k2_s2_hs_f20/...``) that
round-trips through :meth:`Genome.from_canonical`, and a stable hash of it.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, cast, get_args

Activation = Literal["relu6", "hard_swish"]
ACTIVATIONS: tuple[Activation, ...] = get_args(Activation)
"""Activation names a block may use, in their canonical order."""

_ACTIVATION_TOKENS: dict[Activation, str] = {"relu6": "r6", "hard_swish": "hs"}
_TOKEN_ACTIVATIONS: dict[str, Activation] = {v: k for k, v in _ACTIVATION_TOKENS.items()}

Stride = Literal[1, 2]
STRIDES: tuple[Stride, ...] = get_args(Stride)
MIN_STRIDE2_BLOCKS = 2
"""The head's low tap is the last block before the second stride-2 block."""

# Hard structural limits: beyond these a genome is refused outright, whatever the
# search space says (they keep `describe` from being asked to count absurd networks).
MAX_INPUT_SIZE = 1024
MAX_CHANNELS = 4096
MAX_KERNEL_SIZE = 64
MAX_BLOCKS = 256

BLOCK_FIELDS: tuple[str, ...] = ("expand_filters", "kernel_size", "stride", "activation", "filters")
GENOME_FIELDS: tuple[str, ...] = ("input_size", "head_filters", "blocks")


class GenomeError(ValueError):
    """A genome that cannot build a network. ``field`` is a dotted path (``blocks[2].stride``)."""

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: {reason} (got {value!r})")


def _check_int(field: str, value: object, low: int, high: int) -> int:
    # bool is an int subclass; a JSON `true` is not a size.
    if isinstance(value, bool) or not isinstance(value, int):
        raise GenomeError(field, value, "must be an integer")
    if not low <= value <= high:
        raise GenomeError(field, value, f"must be between {low} and {high}")
    return value


_SCHEMA_CONFIG = {"use_attribute_docstrings": True}
"""Lets pydantic (the API's OpenAPI document) take each field's description from its docstring."""


@dataclass(frozen=True, slots=True)
class Block:
    """One MobileNetV2 inverted residual block (1x1 expand, kxk depthwise, 1x1 project)."""

    __pydantic_config__ = _SCHEMA_CONFIG

    expand_filters: int
    """Channels of the 1x1 expansion convolution (followed by BN and the activation)."""
    kernel_size: int
    """Side of the depthwise convolution's kernel, pixels (TensorFlow "same" padding: even sizes are allowed)."""
    stride: Stride
    """Stride of the depthwise convolution: 2 halves the resolution (rounding up)."""
    activation: Activation
    """Activation after the expansion and the depthwise convolution."""
    filters: int
    """Output channels (1x1 projection and BN, no activation); stride 1 and as many input channels add a shortcut."""

    def __post_init__(self) -> None:
        self._validate("block")

    def _validate(self, where: str) -> None:
        _check_int(f"{where}.expand_filters", self.expand_filters, 1, MAX_CHANNELS)
        _check_int(f"{where}.kernel_size", self.kernel_size, 1, MAX_KERNEL_SIZE)
        # 2.0 == 2 in Python; a float stride would leak into the canonical form as "s2.0".
        if isinstance(self.stride, bool) or not isinstance(self.stride, int) or self.stride not in STRIDES:
            raise GenomeError(f"{where}.stride", self.stride, "must be 1 or 2")
        if self.activation not in ACTIVATIONS:
            raise GenomeError(f"{where}.activation", self.activation, f"must be one of {', '.join(ACTIVATIONS)}")
        _check_int(f"{where}.filters", self.filters, 1, MAX_CHANNELS)

    @classmethod
    def from_dict(cls, data: object, where: str = "block") -> Block:
        if not isinstance(data, Mapping):
            raise GenomeError(where, data, "must be an object with " + ", ".join(BLOCK_FIELDS))
        missing = [f for f in BLOCK_FIELDS if f not in data]
        if missing:
            raise GenomeError(f"{where}.{missing[0]}", None, "is required")
        unknown = sorted(set(data) - set(BLOCK_FIELDS))
        if unknown:
            raise GenomeError(f"{where}.{unknown[0]}", data[unknown[0]], "is not a block field")
        block = object.__new__(cls)
        for name in BLOCK_FIELDS:
            object.__setattr__(block, name, data[name])
        block._validate(where)
        return block

    def to_dict(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in BLOCK_FIELDS}

    def token(self) -> str:
        act = _ACTIVATION_TOKENS[self.activation]
        return f"e{self.expand_filters}_k{self.kernel_size}_s{self.stride}_{act}_f{self.filters}"


_BLOCK_TOKEN = re.compile(r"^e(\d+)_k(\d+)_s(\d+)_([a-z0-9]+)_f(\d+)$")
_HEADER_TOKEN = re.compile(r"^i(\d+)_h(\d+)$")


@dataclass(frozen=True, slots=True)
class Genome:
    """A candidate architecture: input size, backbone blocks and LR-ASPP head width (CONTRACT §1)."""

    __pydantic_config__ = _SCHEMA_CONFIG

    input_size: int
    """Side of the square RGB input, pixels."""
    head_filters: int
    """Width of the LR-ASPP head's high branch (1x1 convolution and its sigmoid gate)."""
    blocks: tuple[Block, ...]
    """The backbone's inverted residual blocks, input first; at least two have stride 2."""

    def __post_init__(self) -> None:
        if not isinstance(self.blocks, tuple):
            object.__setattr__(self, "blocks", tuple(self.blocks))
        self._validate()

    def _validate(self) -> None:
        _check_int("input_size", self.input_size, 1, MAX_INPUT_SIZE)
        _check_int("head_filters", self.head_filters, 1, MAX_CHANNELS)
        if len(self.blocks) > MAX_BLOCKS:
            raise GenomeError("blocks", len(self.blocks), f"must hold at most {MAX_BLOCKS} blocks")
        for i, block in enumerate(self.blocks):
            if not isinstance(block, Block):
                raise GenomeError(f"blocks[{i}]", block, "must be a Block")
        stride2 = sum(1 for b in self.blocks if b.stride == 2)
        if stride2 < MIN_STRIDE2_BLOCKS:
            raise GenomeError(
                "blocks",
                f"{stride2} stride-2 block(s)",
                f"must hold at least {MIN_STRIDE2_BLOCKS} blocks with stride 2 (the head's low tap "
                "is the last block before the second stride-2 block)",
            )

    # -- JSON form -----------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: object) -> Genome:
        """Validate a parsed JSON object; raises :class:`GenomeError` naming the field."""
        if not isinstance(data, Mapping):
            raise GenomeError("genome", data, "must be a JSON object with " + ", ".join(GENOME_FIELDS))
        for name in GENOME_FIELDS:
            if name not in data:
                raise GenomeError(name, None, "is required")
        unknown = sorted(set(data) - set(GENOME_FIELDS))
        if unknown:
            raise GenomeError(unknown[0], data[unknown[0]], "is not a genome field")
        raw_blocks = data["blocks"]
        if isinstance(raw_blocks, (str, bytes)) or not isinstance(raw_blocks, Sequence):
            raise GenomeError("blocks", raw_blocks, "must be a list of blocks")
        blocks = tuple(Block.from_dict(b, f"blocks[{i}]") for i, b in enumerate(raw_blocks))
        return cls(input_size=data["input_size"], head_filters=data["head_filters"], blocks=blocks)

    @classmethod
    def from_json(cls, text: str) -> Genome:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GenomeError("genome", text[:40], f"is not valid JSON: {exc.msg} at line {exc.lineno}") from None
        except RecursionError:
            raise GenomeError("genome", text[:40], "is nested too deeply") from None
        return cls.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        return {
            "input_size": self.input_size,
            "head_filters": self.head_filters,
            "blocks": [b.to_dict() for b in self.blocks],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"))

    # -- canonical form ------------------------------------------------------------
    def canonical(self) -> str:
        """The one string form of this genome: ``i<input>_h<head>/<block>/<block>...``."""
        return "/".join([f"i{self.input_size}_h{self.head_filters}", *(b.token() for b in self.blocks)])

    @classmethod
    def from_canonical(cls, text: str) -> Genome:
        """Parse :meth:`canonical` output back into the same genome."""
        tokens = text.strip().split("/")
        header = _HEADER_TOKEN.match(tokens[0])
        if header is None:
            raise GenomeError("canonical", tokens[0], "must start with i<input_size>_h<head_filters>")
        blocks = []
        for i, token in enumerate(tokens[1:]):
            m = _BLOCK_TOKEN.match(token)
            if m is None or m.group(4) not in _TOKEN_ACTIVATIONS:
                raise GenomeError(f"canonical.blocks[{i}]", token, "must look like e<n>_k<n>_s<n>_<r6|hs>_f<n>")
            blocks.append(
                Block(
                    expand_filters=int(m.group(1)),
                    kernel_size=int(m.group(2)),
                    stride=cast(Stride, int(m.group(3))),  # checked by Block's validation
                    activation=_TOKEN_ACTIVATIONS[m.group(4)],
                    filters=int(m.group(5)),
                )
            )
        return cls(input_size=int(header.group(1)), head_filters=int(header.group(2)), blocks=tuple(blocks))

    def hash(self) -> str:
        """A stable 16-hex-digit hash of the canonical form (used for deduplication)."""
        return genome_hash(self.canonical())

    def replace(self, **changes: Any) -> Genome:
        values: dict[str, Any] = {
            "input_size": self.input_size,
            "head_filters": self.head_filters,
            "blocks": self.blocks,
        }
        values.update(changes)
        return Genome(**values)


def genome_hash(canonical: str) -> str:
    return hashlib.sha256(canonical.encode("ascii")).hexdigest()[:16]
