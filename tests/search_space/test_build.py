"""The PyTorch builder against CONTRACT §1 and the analytic counters of CONTRACT §2."""

from __future__ import annotations

from typing import Any

import pytest
import torch
import torch.nn.functional as F
from hypothesis import given, settings
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

from affnas.describe import describe_genome
from search_space.build import AffordanceNet, build_model
from search_space.classes import NUM_CLASSES
from search_space.cost import genome_cost
from search_space.genome import Block, Genome
from search_space.modules import InvertedResidual, LRASPPHead
from search_space.resolve import resolve, same_padding
from testkit.genomes import CONTRACT_GENOME, HAND
from tests.search_space.strategies import genomes


def trainable_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def image(batch: int, size: int) -> torch.Tensor:
    return torch.randn(batch, 3, size, size).contiguous(memory_format=torch.channels_last)


def counted_flops(model: nn.Module, x: torch.Tensor) -> tuple[int, dict[str, int], torch.Tensor]:
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        y = model(x)
    per_op = {str(op): n for op, n in counter.get_flop_counts()["Global"].items()}
    return counter.get_total_flops(), per_op, y


def check_counts(g: Genome, device: str) -> None:
    """FlopCounterMode on the built network (batch 1, channels_last input, inference mode) and its
    trainable parameters equal the analytic counts; the logits have the mask size `describe` reports.

    On the ``meta`` device the network runs on shapes alone: FlopCounterMode counts from the same
    operator calls with the same shapes, at half the cost of computing them.
    """
    torch.manual_seed(0)
    cost = genome_cost(g)
    model = build_model(g)
    assert trainable_params(model) == cost.params
    model = model.eval().to(device)
    x = image(1, g.input_size).to(device)
    assert x.is_contiguous(memory_format=torch.channels_last)
    total, per_op, y = counted_flops(model, x)
    assert total == cost.flops
    assert set(per_op) == {"aten.convolution"}, per_op  # only convolutions carry flops
    mask = describe_genome(g)["mask_size"]
    assert mask == cost.mask_size
    assert tuple(y.shape) == (1, NUM_CLASSES, mask, mask)
    if device != "meta":
        assert torch.isfinite(y).all()


@settings(max_examples=40, deadline=None)
@given(genomes())
def test_built_network_matches_the_analytic_counters(g: Genome) -> None:
    # the fast sample (about 0.2 s a genome); the slow test below checks the same counts on 200 genomes
    check_counts(g, "meta")


@settings(max_examples=20, deadline=None)
@given(genomes())
def test_built_network_matches_the_analytic_counters_on_real_tensors(g: Genome) -> None:
    check_counts(g, "cpu")


def check_training_step(g: Genome) -> None:
    """Forward and backward in training mode reach every parameter, and an optimiser step moves them.

    Batch 2: BatchNorm needs two values per channel once the features are down to 1x1.
    """
    torch.manual_seed(0)
    model = build_model(g).train()
    mask = genome_cost(g).mask_size
    logits = model(image(2, g.input_size))
    assert tuple(logits.shape) == (2, NUM_CLASSES, mask, mask)
    F.cross_entropy(logits, torch.randint(0, NUM_CLASSES, (2, mask, mask))).backward()
    for name, p in model.named_parameters():
        assert p.grad is not None, name
        assert torch.isfinite(p.grad).all(), name
    before = [p.detach().clone() for p in model.parameters()]
    torch.optim.SGD(model.parameters(), lr=0.1).step()
    assert any(not torch.equal(a, p) for a, p in zip(before, model.parameters(), strict=True))


@settings(max_examples=6, deadline=None)
@given(genomes())
def test_forward_and_backward_run(g: Genome) -> None:
    check_training_step(g)


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(genomes())
def test_real_tensors_forward_and_backward_on_200_genomes(g: Genome) -> None:
    # the full sample on real tensors: counts, then a training step (about 0.8 s a genome on CPU,
    # most of it in FlopCounterMode's decomposition of BatchNorm and in BatchNorm's backward)
    check_counts(g, "cpu")
    check_training_step(g)


def test_hand_genome_against_torch() -> None:
    model = build_model(HAND).eval()
    total, _, y = counted_flops(model, image(1, 8))
    assert total == 32928  # the hand count in test_cost.py
    assert trainable_params(model) == 1426
    assert tuple(y.shape) == (1, 3, 4, 4)


def test_contract_example_builds() -> None:
    g = Genome.from_dict(CONTRACT_GENOME)
    model = build_model(g).eval()
    total, _, y = counted_flops(model, image(1, 46))
    assert total == genome_cost(g).flops
    assert tuple(y.shape) == (1, 3, 23, 23)


def test_structure_follows_the_contract() -> None:
    g = Genome(
        input_size=40,
        head_filters=12,
        blocks=(
            Block(16, 3, 2, "relu6", 16),
            Block(24, 4, 1, "hard_swish", 16),
            Block(32, 5, 2, "hard_swish", 24),
        ),
    )
    model = build_model(g)
    assert isinstance(model, AffordanceNet)
    assert model.low_tap == 1 and model.mask_size == 20 and model.input_size == 40
    activations = {"relu6": nn.ReLU6, "hard_swish": nn.Hardswish}
    in_ch = 3
    for cfg, (block, gene) in zip(resolve(g).blocks, zip(model.blocks, g.blocks, strict=True), strict=True):
        assert isinstance(block, InvertedResidual)
        expand_conv, expand_bn, expand_act = block.expand
        assert (expand_conv.in_channels, expand_conv.out_channels, expand_conv.kernel_size) == (
            in_ch,
            gene.expand_filters,
            (1, 1),
        )
        assert expand_conv.bias is None and isinstance(expand_bn, nn.BatchNorm2d)
        assert isinstance(expand_act, activations[gene.activation])
        dw_conv, dw_bn, dw_act = block.depthwise
        assert dw_conv.groups == dw_conv.in_channels == dw_conv.out_channels == gene.expand_filters
        assert dw_conv.kernel_size == (gene.kernel_size, gene.kernel_size)
        assert dw_conv.stride == (gene.stride, gene.stride)
        assert dw_conv.padding == (0, 0) and dw_conv.bias is None  # "same" padding is explicit, in block.pad
        assert isinstance(dw_bn, nn.BatchNorm2d) and isinstance(dw_act, activations[gene.activation])
        assert len(block.project) == 2  # 1x1 conv + BN, no activation
        proj_conv, proj_bn = block.project
        assert (proj_conv.out_channels, proj_conv.kernel_size, proj_conv.bias) == (gene.filters, (1, 1), None)
        assert isinstance(proj_bn, nn.BatchNorm2d)
        before, after = cfg.padding
        if before or after:
            assert isinstance(block.pad, nn.ZeroPad2d) and block.pad.padding == (before, after, before, after)
        assert block.residual == cfg.residual
        in_ch = gene.filters
    head = model.head
    assert isinstance(head, LRASPPHead)
    cbr_conv, _, cbr_act = head.cbr
    assert (cbr_conv.in_channels, cbr_conv.out_channels) == (24, 12) and isinstance(cbr_act, nn.ReLU)
    pool, gate_conv, gate_act = head.scale
    assert isinstance(pool, nn.AdaptiveAvgPool2d) and isinstance(gate_act, nn.Sigmoid)
    assert (gate_conv.in_channels, gate_conv.out_channels, gate_conv.bias) == (24, 12, None)
    assert (head.low_classifier.in_channels, head.low_classifier.out_channels) == (16, 3)
    assert (head.high_classifier.in_channels, head.high_classifier.out_channels) == (12, 3)
    assert head.low_classifier.bias is not None and head.high_classifier.bias is not None


@pytest.mark.parametrize(("filters", "stride", "residual"), [(3, 1, True), (8, 1, False), (3, 2, False)])
def test_identity_shortcut_is_added_exactly_by_the_rule(filters: int, stride: int, residual: bool) -> None:
    # With the projection BN zeroed, the block's own path outputs 0: what is left is the shortcut.
    g = Genome(
        input_size=16,
        head_filters=4,
        blocks=(Block(8, 3, stride, "relu6", filters), Block(8, 3, 2, "relu6", 8), Block(8, 3, 2, "relu6", 8)),
    )
    model = build_model(g).eval()
    block: Any = model.blocks[0]
    bn = block.project[1]
    with torch.no_grad():
        bn.weight.zero_()
        bn.bias.zero_()
        x = image(1, 16)
        y = block(x)
    if residual:
        assert torch.equal(y, x)
    else:
        assert torch.count_nonzero(y) == 0


def test_head_reads_the_low_tap_and_the_last_block() -> None:
    g = Genome(
        input_size=36,
        head_filters=6,
        blocks=(
            Block(16, 3, 1, "relu6", 8),
            Block(16, 3, 2, "relu6", 12),
            Block(16, 3, 1, "relu6", 20),  # low tap: just before the second stride-2 block
            Block(16, 3, 2, "hard_swish", 24),
            Block(16, 3, 2, "hard_swish", 28),
        ),
    )
    model = build_model(g).eval()
    outputs: dict[int, torch.Tensor] = {}
    for i, block in enumerate(model.blocks):
        block.register_forward_hook(lambda _m, _i, out, i=i: outputs.__setitem__(i, out))
    seen: list[tuple[torch.Tensor, ...]] = []
    model.head.register_forward_hook(lambda _m, inputs, _o: seen.append(inputs))
    with torch.no_grad():
        y = model(image(1, 36))
    low, high = seen[0]
    assert torch.equal(low, outputs[2]) and tuple(low.shape) == (1, 20, 18, 18)
    assert torch.equal(high, outputs[4]) and tuple(high.shape) == (1, 28, 5, 5)
    assert tuple(y.shape) == (1, 3, 18, 18)


@pytest.mark.parametrize(("size", "kernel"), [(9, 2), (9, 3), (10, 4), (7, 6), (5, 12), (6, 1)])
def test_stride_1_padding_equals_torch_same(size: int, kernel: int) -> None:
    # PyTorch's padding="same" (stride 1) also puts the odd unit after, as TensorFlow does.
    torch.manual_seed(0)
    conv = nn.Conv2d(4, 4, kernel, groups=4, bias=False)
    same = nn.Conv2d(4, 4, kernel, groups=4, bias=False, padding="same")
    same.weight.data.copy_(conv.weight.data)
    x = torch.randn(1, 4, size, size)
    before, after = same_padding(size, kernel, 1)
    ours = conv(F.pad(x, (before, after, before, after)))
    assert torch.allclose(ours, same(x), atol=1e-6)


@pytest.mark.parametrize(("size", "kernel"), [(9, 2), (9, 3), (10, 3), (10, 4), (7, 6), (1, 5)])
def test_stride_2_output_is_ceil_half(size: int, kernel: int) -> None:
    cfg = resolve(
        Genome(input_size=size, head_filters=4, blocks=(Block(4, kernel, 2, "relu6", 4), Block(4, 3, 2, "relu6", 4)))
    ).blocks[0]
    block = InvertedResidual(cfg).eval()
    with torch.no_grad():
        y = block(torch.randn(1, 3, size, size))
    assert tuple(y.shape[-2:]) == (-(-size // 2),) * 2 == (cfg.out_size,) * 2


def test_channels_last() -> None:
    model = build_model(HAND)
    blocks: Any = model.blocks
    conv = blocks[0].expand[0]
    assert conv.weight.is_contiguous(memory_format=torch.channels_last)
    assert conv.weight.shape[1] == 3
    plain: Any = build_model(HAND, channels_last=False)
    assert plain.blocks[1].depthwise[0].weight.is_contiguous()
    with torch.no_grad():
        y = model.eval()(image(1, 8))
    assert y.is_contiguous(memory_format=torch.channels_last)


def test_unknown_activation_in_the_builder() -> None:
    from search_space.modules import activation_module

    with pytest.raises(ValueError, match="activation: unknown activation 'gelu'"):
        activation_module("gelu")
