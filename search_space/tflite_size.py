"""The size of the ``.tflite`` file the converter writes for a genome's network: a torch-free predictor.

``search_space.cost``'s ``flash_bytes`` is the contract's figure (4 bytes per trained
parameter). The flatbuffer ``worker.tflite`` writes holds more, and in int8 much more than
the weights' bytes; this module counts it from the graph the converter emits, the ops of
:func:`search_space.arena.tflite_ops`:

1. **Tensor data.** Per convolution a weight tensor (``[O, 1, 1, I]``, depthwise
   ``[1, k, k, C]``; 1 byte an element in int8, 4 in fp32; BN folded in) and a bias (``[O]``,
   int32 in int8, float32 in fp32; the gate's bias-free 1x1 gets a zero one), plus the
   int32 constants: RESIZE_BILINEAR's output size, MEAN's axes and, when a residual ADD sits
   at 1x1, the shape its RESHAPE takes (the converter squeezes such an ADD's operand to a
   vector; one constant shared by all of them).
2. **Quantization parameters (int8).** Every weight and bias is quantized per output channel
   (a float32 scale and an int64 zero point per channel), every activation per tensor.
3. **Names and shapes.** Each tensor's name is stored (the converter's names for the Keras
   rebuild's layers, :func:`tflite_tensors`; tens of bytes each), and its shape as int32s;
   each op lists its input and output tensor indices as int32s.
4. **Flatbuffer overhead.** Per tensor its table, per data buffer its table, length prefix
   and 16-byte alignment, per op its table and builtin options, per op kind its operator
   code, and a constant (the model and subgraph tables, the ``min_runtime_version`` and
   ``CONVERSION_METADATA`` buffers): :data:`OVERHEAD_FIT`.

Items 1 to 3 are counted exactly; item 4 is fitted. ``benchmarks/bench_tflm.py`` measures the
prediction against the files (BENCHMARKS.md "board").
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Literal

from search_space.arena import ArenaPrecision, tflite_ops
from search_space.genome import Genome
from search_space.resolve import INPUT_CHANNELS, ResolvedNetwork, resolve

TensorRole = Literal["activation", "weight", "bias", "constant"]
WEIGHT_ELEMENT_BYTES: dict[str, int] = {"fp32": 4, "int8": 1}
BIAS_ELEMENT_BYTES = 4
"""float32 in fp32 models, int32 in int8 models."""
CONSTANT_ELEMENT_BYTES = 4
"""The shape and axis constants are int32."""
INT32_BYTES = 4
"""A shape dimension, an op's input or output index."""
CHANNEL_QUANTIZATION_BYTES = 12
"""Per quantized channel in int8: a float32 scale and an int64 zero point."""
MODEL_NAME = "affordance_net"
"""The Keras rebuild's model name (``worker.tflite.keras_model``): the prefix of the converter's tensor names."""

CONVOLUTIONS = ("CONV_2D", "DEPTHWISE_CONV_2D")
HEAD_LAYERS = {"cbr": "head_cbr", "gate_conv": "head_gate", "high_logits": "head_high_cls",
               "low_logits": "head_low_cls"}
"""The Keras layer of each head convolution of :func:`tflite_ops`."""
HEAD_OUTPUTS: dict[str, tuple[str, str | None]] = {
    "pooled": ("head_pool/Mean", "head_pool/Mean/reduction_indices"),
    "gate": ("head_gate/Sigmoid", None),
    "gated": ("head_mul/Mul", None),
    "up": ("head_up/resize/ResizeBilinear", "head_up/resize/size"),
    "logits": ("Identity", None),
}
"""The converter's name for the output of each other head op of :func:`tflite_ops`, and for its int32 constant."""

OVERHEAD_FIT: dict[str, tuple[int, int, int, int]] = {
    "fp32": (607, 68, 66, 33),
    "int8": (546, 94, 87, 35),
}
"""The flatbuffer's own bytes, = a + b x ops + c x tensors with data + d x op kinds.

Every op writes one tensor, and every other tensor but the graph's input holds data (a weight,
a bias or a constant), so per op is its table, builtin options, output and input index vectors'
length prefixes and its output tensor's table (with an empty buffer entry; in int8, its
quantization table), and per tensor with data is its table, buffer entry, the data's length
prefix and 16-byte alignment (in int8 its quantization table). Per op kind is its operator code;
``a`` the model and subgraph tables, the graph input and the ``min_runtime_version`` and
``CONVERSION_METADATA`` buffers. Least squares of the file less :func:`counted_tflite_bytes`
over 45 files per precision measured by ``benchmarks/bench_tflm.py``: the 36 genomes of
``--genomes 60 --seed 3 --out fit3.jsonl`` converted before that run was stopped (to save
conversion time on a shared machine) and the 9 genomes of tests/search_space/
test_tflite_size.py's ``MEASURED`` (``--genome ... --out special.jsonl``, residual ADDs at 1x1
and a network without HARD_SWISH among them), refitted with ``--from both.jsonl --fit``; worst
residual 61 bytes in fp32 and 60 in int8 (0.08% and 0.18% of that genome's file). What is left
is mostly the alignment padding of int8's odd-sized weights, which depends on where the builder
places each buffer. Out of sample (seed 4, BENCHMARKS.md "board") the worst errors are smaller
than the 2 % goal by more than an order of magnitude.
"""


@dataclass(frozen=True, slots=True)
class TFLiteTensor:
    """One tensor of the converted flatbuffer: its name, shape and what it holds."""

    name: str
    shape: tuple[int, ...]
    role: TensorRole
    channels: int = 1
    """Output channels of a weight or bias: the number of its per-channel quantization parameters."""

    @property
    def elements(self) -> int:
        return math.prod(self.shape)

    def data_bytes(self, precision: ArenaPrecision) -> int:
        """Bytes of the buffer holding its values (0 for an activation, which TFLM plans in the arena)."""
        if self.role == "weight":
            return self.elements * WEIGHT_ELEMENT_BYTES[precision]
        if self.role == "bias":
            return self.elements * BIAS_ELEMENT_BYTES
        if self.role == "constant":
            return self.elements * CONSTANT_ELEMENT_BYTES
        return 0

    def quantization_channels(self, precision: ArenaPrecision) -> int:
        """Scales (and zero points) of its quantization parameters: per channel, per tensor, or none."""
        if precision != "int8" or self.role == "constant":
            return 0
        return self.channels if self.role in ("weight", "bias") else 1


@dataclass(frozen=True, slots=True)
class TFLiteGraph:
    """What the flatbuffer holds, for :func:`predicted_tflite_bytes`."""

    tensors: tuple[TFLiteTensor, ...]
    op_kinds: tuple[str, ...]
    """Every op's builtin kind, in execution order."""
    op_indices: int
    """Input and output tensor indices over all ops."""


def _prefixed(*parts: str) -> str:
    return ";".join(f"{MODEL_NAME}/{p}" for p in parts)


def _conv_names(layer: str, conv: str, activation: tuple[str, str] | None) -> tuple[str, str, str]:
    """(weight, bias, output) names of a convolution layer, with the activation the converter fused into it."""
    fused = [f"{activation[0]}/{activation[1]}"] if activation else []
    bias = _prefixed(*fused, f"{layer}/BiasAdd", f"{layer}/{conv}", f"{layer}/Squeeze")
    return _prefixed(f"{layer}/{conv}"), bias, bias + "1"


def tflite_graph(net: ResolvedNetwork) -> TFLiteGraph:
    """The tensors and ops of the converted flatbuffer (fp32 and int8 alike), from :func:`tflite_ops`.

    Names are those the converter gives the Keras rebuild's tensors (``worker.tflite.keras_model``
    names its layers ``b{i}_expand``, ``b{i}_dw``, ``head_cbr``...): a convolution's bias carries
    the names of the ops folded into it (``.../BiasAdd;.../convolution;.../Squeeze``, a fused
    ReLU6 or ReLU first), its output the same name with a ``1`` appended.
    """
    ops = tflite_ops(net)
    channels = {"input": INPUT_CHANNELS}
    tensors = [TFLiteTensor("input", (1, net.input_size, net.input_size, INPUT_CHANNELS), "activation")]
    ops_out: list[tuple[str, int]] = []  # (kind, input and output indices)
    unnamed = 0  # the converter's own constants are "arith.constant", "arith.constant1", ...
    # Residual ADDs at 1x1, by channels: those of equal width share their RESHAPE's shape constant.
    squeezed = Counter(b.out_channels for b in net.blocks if b.residual and b.out_size == 1)
    shared: set[int] = set()

    def constant_name() -> str:
        nonlocal unnamed
        unnamed += 1
        return "arith.constant" + (str(unnamed - 1) if unnamed > 1 else "")

    for i, op in enumerate(ops):
        c = channels[op.output] = op.channels or channels[op.inputs[0]]
        side = math.isqrt(op.elements // c)
        out_shape = (1, side, side, c)
        block_name, _, part = op.output.partition(".")
        if op.kind in CONVOLUTIONS:
            fused_relu6 = ops[i + 1].kind != "HARD_SWISH"
            if part:  # a block's convolution
                k = net.blocks[int(block_name[1:])].kernel_size
                layer = f"{block_name}_{part}"
                conv = "depthwise" if op.kind == "DEPTHWISE_CONV_2D" else "convolution"
                act = (f"{layer}_act", "Relu6") if part != "project" and fused_relu6 else None
                weight, bias, out = _conv_names(layer, conv, act)
            else:
                k = 1
                layer = HEAD_LAYERS[op.output]
                weight, bias, out = _conv_names(layer, "convolution", (layer, "Relu") if op.output == "cbr" else None)
                if op.output == "gate_conv":  # no bias in the Keras layer: the converter adds a zero one
                    bias, out = constant_name(), _prefixed(f"{layer}/convolution1")
            w_shape = (1, k, k, c) if op.kind == "DEPTHWISE_CONV_2D" else (c, 1, 1, channels[op.inputs[0]])
            tensors += [TFLiteTensor(weight, w_shape, "weight", c), TFLiteTensor(bias, (c,), "bias", c),
                        TFLiteTensor(out, out_shape, "activation")]
        elif op.kind == "HARD_SWISH":
            hs = f"{block_name}_{part}"
            tensors.append(TFLiteTensor(_prefixed(f"{hs}/mul", f"{hs}/Relu6", f"{hs}/add", f"{hs}/truediv"),
                                        out_shape, "activation"))
        elif op.kind == "ADD" and part:  # a residual
            if side == 1:  # the converter squeezes the branch to a vector (RESHAPE) and adds it as a bias
                squeeze = _prefixed(f"{block_name}_add/Squeeze")
                if squeezed[c] > 1:  # one shape constant [c] for all of them
                    if c not in shared:
                        tensors.append(TFLiteTensor(constant_name(), (1,), "constant"))
                        shared.add(c)
                else:
                    tensors.append(TFLiteTensor(squeeze, (1,), "constant"))
                    squeeze += "1"
                tensors.append(TFLiteTensor(squeeze, (c,), "activation"))
                ops_out.append(("RESHAPE", 3))
                name = _prefixed(f"{block_name}_add/BiasAdd")
            else:
                name = _prefixed(f"{block_name}_add/Add")
            tensors.append(TFLiteTensor(name, out_shape, "activation"))
        else:  # the head's other ops
            name, constant = HEAD_OUTPUTS[op.output]
            if constant:
                tensors.append(TFLiteTensor(_prefixed(constant), (2,), "constant"))
            tensors.append(TFLiteTensor(name if op.output == "logits" else _prefixed(name), out_shape, "activation"))
        ops_out.append((op.kind, len(op.inputs) + 1 + (2 if op.kind in CONVOLUTIONS else 0)
                        + (1 if op.kind in ("MEAN", "RESIZE_BILINEAR") else 0)))
    return TFLiteGraph(tuple(tensors), tuple(k for k, _ in ops_out), sum(n for _, n in ops_out))


def _string_bytes(text: str) -> int:
    """A flatbuffer string: a 4-byte length, the UTF-8 bytes and a NUL, padded to 4 bytes."""
    return -(-(INT32_BYTES + len(text.encode()) + 1) // 4) * 4


def counted_tflite_bytes(graph: TFLiteGraph, precision: ArenaPrecision) -> int:
    """The bytes of the file counted exactly: tensor data, quantization parameters, names, shapes, op indices."""
    total = INT32_BYTES * graph.op_indices
    for t in graph.tensors:
        total += t.data_bytes(precision) + _string_bytes(t.name) + INT32_BYTES * len(t.shape)
        total += CHANNEL_QUANTIZATION_BYTES * t.quantization_channels(precision)
    return total


def overhead_features(graph: TFLiteGraph) -> tuple[int, int, int, int]:
    """(1, ops, tensors with data, op kinds): what :data:`OVERHEAD_FIT` multiplies."""
    data = sum(1 for t in graph.tensors if t.role != "activation")
    return 1, len(graph.op_kinds), data, len(set(graph.op_kinds))


def predicted_tflite_bytes(genome_or_net: Genome | ResolvedNetwork, precision: ArenaPrecision) -> int:
    """The size of the ``.tflite`` file ``worker.tflite`` writes for the network, at ``precision``."""
    net = genome_or_net if isinstance(genome_or_net, ResolvedNetwork) else resolve(genome_or_net)
    graph = tflite_graph(net)
    fit = OVERHEAD_FIT[precision]
    return counted_tflite_bytes(graph, precision) + sum(c * f for c, f in zip(fit, overhead_features(graph),
                                                                                strict=True))
