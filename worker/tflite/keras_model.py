"""The PyTorch network of a genome rebuilt as a Keras 3 functional model (NHWC), weights copied.

Shapes come from :func:`search_space.resolve.resolve`, weights from the PyTorch modules of
:mod:`search_space.modules`. Each BatchNorm is folded into the convolution before it (in
float64, with that BN's own ``eps``), as the TFLite converter would fold it anyway:
``w' = w * gamma / sqrt(var + eps)``, ``b' = beta - mean * gamma / sqrt(var + eps)``.

Layout notes:

- PyTorch conv weights are OIHW; Keras ``Conv2D`` wants HWIO and ``DepthwiseConv2D``
  ``(kh, kw, C, 1)``.
- The PyTorch builder pads like TensorFlow's "same" (the extra element of an odd total
  after), so the depthwise layers use ``padding="same"`` and no explicit pad.
- Hard-swish is ``x * relu6(x + 3) / 6`` in both (``keras.activations.hard_silu``); the
  converter fuses it into one ``HARD_SWISH`` op.
- PyTorch's ``F.interpolate(..., mode="bilinear", align_corners=False)`` is TensorFlow's
  bilinear resize with half-pixel centres (``keras.layers.Resizing``), ``RESIZE_BILINEAR``
  with ``half_pixel_centers=True`` in TFLite.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from search_space.classes import NUM_CLASSES
from search_space.genome import Genome
from search_space.resolve import INPUT_CHANNELS, ResolvedNetwork, resolve
from worker.tflite.deps import require


def _numpy(t: torch.Tensor) -> np.ndarray:
    return np.array(t.detach().cpu().to(torch.float64).numpy(), dtype=np.float64)


def fold_bn(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> tuple[np.ndarray, np.ndarray]:
    """``conv`` then ``bn`` (eval mode) as one convolution: (OIHW weight, bias), float64."""
    if bn.running_mean is None or bn.running_var is None:
        raise ValueError("BatchNorm without running statistics cannot be folded")
    w = _numpy(conv.weight)
    gamma = _numpy(bn.weight) if bn.weight is not None else np.ones(w.shape[0])
    beta = _numpy(bn.bias) if bn.bias is not None else np.zeros(w.shape[0])
    scale = gamma / np.sqrt(_numpy(bn.running_var) + bn.eps)
    bias = beta - _numpy(bn.running_mean) * scale
    if conv.bias is not None:
        bias = bias + _numpy(conv.bias) * scale
    return w * scale[:, None, None, None], bias


def _hwio(w: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(w.transpose(2, 3, 1, 0), dtype=np.float32)


def _depthwise(w: np.ndarray) -> np.ndarray:
    # (C, 1, kh, kw) → (kh, kw, C, 1)
    return np.ascontiguousarray(w.transpose(2, 3, 0, 1), dtype=np.float32)


def _f32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


def _check_shapes(model: Any, net: ResolvedNetwork) -> None:
    blocks = getattr(model, "blocks", None)
    head = getattr(model, "head", None)
    if blocks is None or head is None or len(blocks) != len(net.blocks):
        raise ValueError("model: not the AffordanceNet of this genome (blocks or head missing, or another depth)")
    for cfg, block in zip(net.blocks, blocks, strict=True):
        expand, dw, project = block.expand[0], block.depthwise[0], block.project[0]
        got = (expand.in_channels, expand.out_channels, dw.kernel_size[0], dw.stride[0], project.out_channels)
        want = (cfg.in_channels, cfg.expand_filters, cfg.kernel_size, cfg.stride, cfg.out_channels)
        if got != want:
            raise ValueError(f"model: block {cfg.index} has (in, expand, kernel, stride, out) {got}, genome {want}")
    if head.cbr[0].out_channels != net.head_filters:
        raise ValueError(f"model: head has {head.cbr[0].out_channels} filters, genome {net.head_filters}")


def build_keras_model(torch_model: nn.Module, genome: Genome) -> Any:
    """A ``keras.Model`` computing ``model`` (an ``AffordanceNet`` of ``genome``) on NHWC input, batch 1.

    Input ``(1, S, S, 3)`` float32, output ``(1, m, m, 3)`` logits. Raises ``ValueError`` if the
    model's layers are not those of the genome.
    """
    keras = require("keras")
    net = resolve(genome)
    model: Any = torch_model  # an AffordanceNet, read by attribute (its submodules are untyped nn.Module)
    _check_shapes(model, net)
    layers = keras.layers
    weights: list[tuple[Any, list[np.ndarray]]] = []

    def conv1x1(x: Any, w: np.ndarray, b: np.ndarray | None, activation: str | None, name: str) -> Any:
        layer = layers.Conv2D(w.shape[0], 1, use_bias=b is not None, activation=activation, name=name)
        y = layer(x)
        weights.append((layer, [_hwio(w)] + ([_f32(b)] if b is not None else [])))
        return y

    def act(x: Any, activation: str, name: str) -> Any:
        if activation == "relu6":
            return layers.ReLU(max_value=6.0, name=name)(x)
        if activation == "hard_swish":
            return layers.Activation(keras.activations.hard_silu, name=name)(x)
        raise ValueError(f"activation: unknown activation {activation!r}")

    inputs = keras.Input(shape=(net.input_size, net.input_size, INPUT_CHANNELS), batch_size=1, name="input")
    x = inputs
    low = x
    for cfg, block in zip(net.blocks, model.blocks, strict=True):
        name = f"b{cfg.index}"
        w, b = fold_bn(block.expand[0], block.expand[1])
        y = act(conv1x1(x, w, b, None, f"{name}_expand"), cfg.activation, f"{name}_expand_act")
        w, b = fold_bn(block.depthwise[0], block.depthwise[1])
        dw = layers.DepthwiseConv2D(cfg.kernel_size, strides=cfg.stride, padding="same", name=f"{name}_dw")
        y = dw(y)
        weights.append((dw, [_depthwise(w), _f32(b)]))
        y = act(y, cfg.activation, f"{name}_dw_act")
        w, b = fold_bn(block.project[0], block.project[1])
        y = conv1x1(y, w, b, None, f"{name}_project")
        x = layers.Add(name=f"{name}_add")([x, y]) if cfg.residual else y
        if cfg.index == net.low_tap:
            low = x
    head = model.head
    w, b = fold_bn(head.cbr[0], head.cbr[1])
    cbr = conv1x1(x, w, b, "relu", "head_cbr")
    pooled = layers.GlobalAveragePooling2D(keepdims=True, name="head_pool")(x)
    gate = conv1x1(pooled, _numpy(head.scale[1].weight), None, "sigmoid", "head_gate")
    gated = layers.Multiply(name="head_mul")([cbr, gate])
    m = net.mask_size
    up = layers.Resizing(m, m, interpolation="bilinear", name="head_up")(gated)
    high_cls, low_cls = head.high_classifier, head.low_classifier
    high_logits = conv1x1(up, _numpy(high_cls.weight), _numpy(high_cls.bias), None, "head_high_cls")
    low_logits = conv1x1(low, _numpy(low_cls.weight), _numpy(low_cls.bias), None, "head_low_cls")
    logits = layers.Add(name="logits")([low_logits, high_logits])
    kmodel = keras.Model(inputs, logits, name="affordance_net")
    for layer, values in weights:
        layer.set_weights(values)
    if tuple(kmodel.output.shape) != (1, m, m, NUM_CLASSES):
        raise RuntimeError(f"keras model output {tuple(kmodel.output.shape)}, expected {(1, m, m, NUM_CLASSES)}")
    return kmodel
