"""The arena TensorFlow Lite Micro allocates for a genome's network: a torch-free predictor.

``search_space.cost``'s ``peak_ram_bytes`` is the contract's figure (float32 activations, BN
and activations in place). What a board must give TFLM as its ``tensor_arena`` differs in
three ways, modelled here from the graph the TFLite converter emits (``worker.tflite``):

1. Every op has its own output tensor: HARD_SWISH (ReLU6, ReLU and the sigmoid fuse into the
   convolution or are a LOGISTIC op of their own), the residual ADD, the head's MUL and ADD.
2. The tensors are laid out by TFLM's greedy memory planner (largest first, each at the lowest
   offset free for its whole lifetime, sizes rounded up to 16 bytes), which can leave gaps; this
   is the arena's *head*. Elements are 4 bytes in fp32 and 1 byte in full-int8 models.
3. A persistent *tail* holds a TfLiteEvalTensor per tensor (weights included), a node struct per
   op, each op's data (convolutions keep a per-output-channel multiplier and shift, in fp32
   models too) and, in int8, the input's and output's quantization structs.

``benchmarks/bench_tflm.py`` measures how close it is (BENCHMARKS.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from search_space.classes import NUM_CLASSES
from search_space.genome import Genome
from search_space.resolve import INPUT_CHANNELS, ResolvedNetwork, resolve

ArenaPrecision = Literal["fp32", "int8"]
ARENA_ELEMENT_BYTES: dict[str, int] = {"fp32": 4, "int8": 1}
ARENA_ALIGNMENT = 16
"""TFLM's ``MicroArenaBufferAlignment()``: every planned buffer's size is rounded up to it."""

EVAL_TENSOR_BYTES = 24
"""``sizeof(TfLiteEvalTensor)`` on a 64-bit host (12 on a 32-bit board)."""
NODE_BYTES = 64
"""``sizeof(NodeAndRegistration)`` on a 64-bit host."""
CHANNEL_OP_DATA_BYTES = 8
"""Per output channel of every CONV_2D and DEPTHWISE_CONV_2D: an int32 multiplier and an int32 shift."""
TAIL_FIT: dict[str, tuple[int, int, int, int]] = {
    "fp32": (1341, 356, 34, 21),
    "int8": (1405, 356, 34, 21),
}
"""The rest of the persistent tail, bytes = a + b x blocks + c x HARD_SWISH ops + d x residual ADDs.

That is the op data other than the per-channel arrays (the ops' OpData structs, allocation
bookkeeping), plus the input's and output's persistent TfLiteTensors and, in int8, their
quantization structs (hence int8's +64). Least squares of ``tail - 24 x tensors - 64 x ops -
8 x conv channels`` over 68 genomes measured in TFLM: the 32 that converted of
``benchmarks/bench_tflm.py --genomes 40 --seed 1 --out fit.jsonl``, the first 29 of the seed-0
run (``--genomes 200 --seed 0``) and the 7 golden genomes of tests/search_space/test_arena.py;
worst residual 229 bytes (1.3% of that genome's tail; 80 bytes on the 3-block test genomes).
These are the host interpreter's (64-bit) struct sizes: a 32-bit board's tail is smaller.
"""


@dataclass(frozen=True, slots=True)
class TFLiteOp:
    """One op of the converted graph: its kind, the tensors it reads and the one it writes."""

    kind: str
    inputs: tuple[str, ...]
    output: str
    elements: int
    """Elements of the output tensor."""
    channels: int = 0
    """Output channels of a CONV_2D / DEPTHWISE_CONV_2D (0 for other ops)."""


def tflite_ops(net: ResolvedNetwork) -> list[TFLiteOp]:
    """The ops, in execution order, that the TFLite converter emits for the network (fp32 and int8 alike).

    Per block: CONV_2D (expand; ReLU6 fused), HARD_SWISH if hard-swish, DEPTHWISE_CONV_2D
    (ReLU6 fused), HARD_SWISH if hard-swish, CONV_2D (project), ADD if residual. Head: CONV_2D
    (cbr, ReLU fused), MEAN (absent when the high features are 1x1), CONV_2D (gate), LOGISTIC,
    MUL, RESIZE_BILINEAR, CONV_2D (high classifier), CONV_2D (low classifier, so the low tap
    lives until then), ADD. (At 1x1 resolution deep in a network the converter sometimes
    rewrites a residual ADD further; the head's plan is unaffected, the tail by ~100 bytes.)
    """
    ops: list[TFLiteOp] = []
    x = "input"
    low = x
    for b in net.blocks:
        n = f"b{b.index}"
        hs = b.activation == "hard_swish"
        e_in, e_out = b.expand_filters * b.in_size**2, b.expand_filters * b.out_size**2
        ops.append(TFLiteOp("CONV_2D", (x,), f"{n}.expand", e_in, b.expand_filters))
        y = f"{n}.expand"
        if hs:
            ops.append(TFLiteOp("HARD_SWISH", (y,), f"{n}.expand_act", e_in))
            y = f"{n}.expand_act"
        ops.append(TFLiteOp("DEPTHWISE_CONV_2D", (y,), f"{n}.dw", e_out, b.expand_filters))
        y = f"{n}.dw"
        if hs:
            ops.append(TFLiteOp("HARD_SWISH", (y,), f"{n}.dw_act", e_out))
            y = f"{n}.dw_act"
        out = b.out_channels * b.out_size**2
        ops.append(TFLiteOp("CONV_2D", (y,), f"{n}.project", out, b.out_channels))
        y = f"{n}.project"
        if b.residual:
            ops.append(TFLiteOp("ADD", (x, y), f"{n}.add", out))
            y = f"{n}.add"
        x = y
        if b.index == net.low_tap:
            low = x
    hf, hs2, ls2 = net.head_filters, net.high.out_size**2, net.low.out_size**2
    ops += [
        TFLiteOp("CONV_2D", (x,), "cbr", hf * hs2, hf),
    ]
    pooled = x
    if hs2 > 1:  # the converter drops the average over a 1x1 map: the gate reads the high features
        ops.append(TFLiteOp("MEAN", (x,), "pooled", net.high.out_channels))
        pooled = "pooled"
    ops += [
        TFLiteOp("CONV_2D", (pooled,), "gate_conv", hf, hf),
        TFLiteOp("LOGISTIC", ("gate_conv",), "gate", hf),
        TFLiteOp("MUL", ("cbr", "gate"), "gated", hf * hs2),
        TFLiteOp("RESIZE_BILINEAR", ("gated",), "up", hf * ls2),
        TFLiteOp("CONV_2D", ("up",), "high_logits", NUM_CLASSES * ls2, NUM_CLASSES),
        TFLiteOp("CONV_2D", (low,), "low_logits", NUM_CLASSES * ls2, NUM_CLASSES),
        TFLiteOp("ADD", ("low_logits", "high_logits"), "logits", NUM_CLASSES * ls2),
    ]
    return ops


@dataclass(frozen=True, slots=True)
class ArenaBuffer:
    name: str
    size: int
    """Bytes, rounded up to :data:`ARENA_ALIGNMENT`."""
    first: int
    """Index of the op that writes it (0 for the graph input)."""
    last: int
    """Index of the last op that reads it (the last op for the graph output)."""


def arena_buffers(net: ResolvedNetwork, precision: ArenaPrecision) -> list[ArenaBuffer]:
    """The non-persistent tensors TFLM plans, with their lifetimes in op indices (inclusive)."""
    elem = ARENA_ELEMENT_BYTES[precision]
    ops = tflite_ops(net)
    sizes = {"input": INPUT_CHANNELS * net.input_size**2}
    first = {"input": 0}
    last = {"input": 0}
    for i, op in enumerate(ops):
        for name in op.inputs:
            last[name] = max(last[name], i)
        sizes[op.output], first[op.output], last[op.output] = op.elements, i, i
    last[ops[-1].output] = len(ops) - 1

    def aligned(elements: int) -> int:
        return -(-elements * elem // ARENA_ALIGNMENT) * ARENA_ALIGNMENT

    return [ArenaBuffer(name, aligned(sizes[name]), first[name], last[name]) for name in sizes]


def greedy_plan(buffers: list[ArenaBuffer]) -> dict[str, int]:
    """Offsets of TFLM's ``GreedyMemoryPlanner``: largest first (a stable sort), each at the lowest free offset.

    A buffer goes into the first gap, in offset order, between the buffers already placed that
    are alive at some common op, or after the last of them.
    """
    # TFLM fills its sort array from the end and bubble-sorts it (stable): equal sizes go last-added first.
    order = sorted(reversed(range(len(buffers))), key=lambda i: -buffers[i].size)
    placed: list[tuple[int, ArenaBuffer]] = []  # (offset, buffer), kept sorted by offset
    offsets: dict[str, int] = {}
    for i in order:
        buf = buffers[i]
        candidate = 0
        for offset, other in placed:
            if other.first > buf.last or buf.first > other.last:
                continue  # never alive at the same time
            if offset - candidate >= buf.size:
                break
            candidate = max(candidate, offset + other.size)
        offsets[buf.name] = candidate
        placed.append((candidate, buf))
        placed.sort(key=lambda entry: entry[0])
    return offsets


def predicted_arena_head_bytes(net: ResolvedNetwork, precision: ArenaPrecision) -> int:
    """The planned (non-persistent) part of TFLM's arena: :func:`greedy_plan` over :func:`arena_buffers`."""
    buffers = arena_buffers(net, precision)
    offsets = greedy_plan(buffers)
    return max(offsets[b.name] + b.size for b in buffers)


def predicted_arena_tail_bytes(net: ResolvedNetwork, precision: ArenaPrecision) -> int:
    """The persistent part of TFLM's arena (see :data:`TAIL_FIT` for where its constants come from)."""
    ops = tflite_ops(net)
    convs = sum(1 for op in ops if op.channels)
    # Activations (the input and one output per op), a weight and a bias per convolution, and
    # the MEAN axes and RESIZE size constants.
    tensors = 1 + len(ops) + 2 * convs + sum(1 for op in ops if op.kind in ("MEAN", "RESIZE_BILINEAR"))
    channels = sum(op.channels for op in ops)
    hard_swish = sum(1 for op in ops if op.kind == "HARD_SWISH")
    residual = sum(1 for b in net.blocks if b.residual)
    a, per_block, per_hard_swish, per_residual = TAIL_FIT[precision]
    rest = a + per_block * len(net.blocks) + per_hard_swish * hard_swish + per_residual * residual
    return EVAL_TENSOR_BYTES * tensors + NODE_BYTES * len(ops) + CHANNEL_OP_DATA_BYTES * channels + rest


def predicted_arena_bytes(genome_or_net: Genome | ResolvedNetwork, precision: ArenaPrecision) -> int:
    """The ``tensor_arena`` TFLM allocates for the converted network: planned head plus persistent tail."""
    net = genome_or_net if isinstance(genome_or_net, ResolvedNetwork) else resolve(genome_or_net)
    return predicted_arena_head_bytes(net, precision) + predicted_arena_tail_bytes(net, precision)
