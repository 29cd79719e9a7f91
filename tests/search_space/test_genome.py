"""The genome value object: validation errors, JSON and canonical round-trips, the hash."""

from __future__ import annotations

import dataclasses
import json

import pytest
from hypothesis import given, settings

from search_space.genome import Block, Genome, GenomeError, genome_hash
from testkit.genomes import CONTRACT_GENOME, contract_genome
from tests.search_space.strategies import genomes


def refuse(data: object) -> GenomeError:
    with pytest.raises(GenomeError) as info:
        Genome.from_dict(data)
    return info.value


# -- the contract example ------------------------------------------------------------


def test_contract_example_parses_to_the_fields_given() -> None:
    g = Genome.from_dict(contract_genome())
    assert g.input_size == 46
    assert g.head_filters == 10
    assert len(g.blocks) == 3
    assert g.blocks[1] == Block(expand_filters=34, kernel_size=4, stride=1, activation="hard_swish", filters=24)
    assert g.to_dict() == CONTRACT_GENOME


def test_canonical_form_of_the_contract_example() -> None:
    g = Genome.from_dict(contract_genome())
    assert g.canonical() == "i46_h10/e10_k2_s2_hs_f20/e34_k4_s1_hs_f24/e26_k6_s2_r6_f40"
    assert Genome.from_canonical(g.canonical()) == g


def test_hash_is_16_hex_digits_of_sha256_of_the_canonical_form() -> None:
    import hashlib

    g = Genome.from_dict(contract_genome())
    expected = hashlib.sha256(g.canonical().encode("ascii")).hexdigest()[:16]
    assert g.hash() == expected == genome_hash(g.canonical())
    assert len(g.hash()) == 16 and int(g.hash(), 16) >= 0
    # pinned: stored candidates and the dedup cache key rely on this value never changing
    assert g.hash() == "868d91bf11beeeb7"


def test_field_order_in_json_does_not_change_canonical_or_hash() -> None:
    data = contract_genome()
    shuffled = {
        "blocks": [dict(reversed(list(b.items()))) for b in data["blocks"]],
        "head_filters": 10,
        "input_size": 46,
    }
    assert Genome.from_dict(shuffled).canonical() == Genome.from_dict(data).canonical()
    assert Genome.from_dict(shuffled).hash() == Genome.from_dict(data).hash()


def test_any_field_change_changes_canonical_and_hash() -> None:
    base = Genome.from_dict(contract_genome())
    variants = [
        base.replace(input_size=48),
        base.replace(head_filters=12),
        base.replace(blocks=(*base.blocks, base.blocks[1])),
    ]
    first, second, third = base.blocks
    for changed in (
        dataclasses.replace(first, expand_filters=11),
        dataclasses.replace(first, kernel_size=3),
        dataclasses.replace(first, activation="relu6"),
        dataclasses.replace(first, filters=21),
    ):
        variants.append(base.replace(blocks=(changed, second, third)))
    variants.append(base.replace(blocks=(first, dataclasses.replace(second, stride=2), third)))
    forms = {base.canonical()} | {v.canonical() for v in variants}
    hashes = {base.hash()} | {v.hash() for v in variants}
    assert len(forms) == len(hashes) == len(variants) + 1


def test_genome_is_frozen_and_hashable() -> None:
    g = Genome.from_dict(contract_genome())
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.input_size = 48  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.blocks[0].stride = 1  # type: ignore[misc]
    assert {g, Genome.from_dict(contract_genome())} == {g}


def test_direct_construction_turns_a_block_list_into_a_tuple() -> None:
    g = Genome.from_dict(contract_genome())
    again = Genome(input_size=46, head_filters=10, blocks=list(g.blocks))  # type: ignore[arg-type]
    assert isinstance(again.blocks, tuple)
    assert again == g


def test_json_text_round_trip() -> None:
    g = Genome.from_dict(contract_genome())
    assert Genome.from_json(g.to_json()) == g
    assert json.loads(g.to_json()) == CONTRACT_GENOME


# -- property tests --------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(genomes())
def test_canonical_and_json_round_trip(g: Genome) -> None:
    assert Genome.from_canonical(g.canonical()) == g
    assert Genome.from_dict(g.to_dict()) == g
    assert Genome.from_dict(json.loads(json.dumps(g.to_dict()))) == g
    assert Genome.from_json(g.to_json()) == g
    # the hash is a function of the canonical form alone, recomputed the same way every time
    assert g.hash() == Genome.from_canonical(g.canonical()).hash() == genome_hash(g.canonical())


@settings(max_examples=200, deadline=None)
@given(genomes(), genomes())
def test_canonical_form_is_injective(a: Genome, b: Genome) -> None:
    assert (a.canonical() == b.canonical()) == (a == b)


# -- validation errors: each names the field (dotted path) and shows the value -----------------

GENOME_FIELD_CASES = [
    ("input_size", "46", "must be an integer"),
    ("input_size", 46.0, "must be an integer"),
    ("input_size", True, "must be an integer"),
    ("input_size", None, "must be an integer"),
    ("input_size", 0, "must be between"),
    ("input_size", -2, "must be between"),
    ("input_size", 100_000, "must be between"),
    ("head_filters", "10", "must be an integer"),
    ("head_filters", False, "must be an integer"),
    ("head_filters", 0, "must be between"),
    ("head_filters", 1_000_000, "must be between"),
]


@pytest.mark.parametrize(("field", "value", "reason"), GENOME_FIELD_CASES)
def test_bad_genome_field(field: str, value: object, reason: str) -> None:
    data = contract_genome()
    data[field] = value
    err = refuse(data)
    assert err.field == field
    assert err.value == value and type(err.value) is type(value)
    assert reason in str(err)
    assert str(err).startswith(f"{field}: ")
    assert repr(value) in str(err)


BLOCK_FIELD_CASES = [
    ("expand_filters", "10", "must be an integer"),
    ("expand_filters", 10.5, "must be an integer"),
    ("expand_filters", True, "must be an integer"),
    ("expand_filters", 0, "must be between"),
    ("expand_filters", 5000, "must be between"),
    ("kernel_size", [3], "must be an integer"),
    ("kernel_size", 0, "must be between"),
    ("kernel_size", 65, "must be between"),
    ("filters", None, "must be an integer"),
    ("filters", -1, "must be between"),
    ("stride", 3, "must be 1 or 2"),
    ("stride", 0, "must be 1 or 2"),
    ("stride", True, "must be 1 or 2"),
    ("stride", 2.0, "must be 1 or 2"),
    ("stride", "2", "must be 1 or 2"),
    ("activation", "relu", "must be one of relu6, hard_swish"),
    ("activation", "Relu6", "must be one of relu6, hard_swish"),
    ("activation", 6, "must be one of relu6, hard_swish"),
]


@pytest.mark.parametrize(("field", "value", "reason"), BLOCK_FIELD_CASES)
def test_bad_block_field(field: str, value: object, reason: str) -> None:
    data = contract_genome()
    data["blocks"][1][field] = value
    err = refuse(data)
    assert err.field == f"blocks[1].{field}"
    assert err.value == value and type(err.value) is type(value)
    assert reason in str(err)
    assert str(err).startswith(f"blocks[1].{field}: ")
    assert repr(value) in str(err)


def test_float_stride_would_not_round_trip_so_it_is_refused() -> None:
    # 2.0 == 2 in Python; accepting it would make the canonical form "s2.0", which does not parse.
    data = contract_genome()
    data["blocks"][0]["stride"] = 2.0
    assert refuse(data).field == "blocks[0].stride"


@pytest.mark.parametrize("field", ["input_size", "head_filters", "blocks"])
def test_missing_genome_field(field: str) -> None:
    data = contract_genome()
    del data[field]
    err = refuse(data)
    assert err.field == field
    assert "is required" in str(err)


@pytest.mark.parametrize("field", ["expand_filters", "kernel_size", "stride", "activation", "filters"])
def test_missing_block_field(field: str) -> None:
    data = contract_genome()
    del data["blocks"][2][field]
    err = refuse(data)
    assert err.field == f"blocks[2].{field}"
    assert "is required" in str(err)


def test_unknown_genome_field() -> None:
    data = contract_genome()
    data["width_multiplier"] = 1.0
    err = refuse(data)
    assert err.field == "width_multiplier"
    assert err.value == 1.0
    assert "is not a genome field" in str(err)


def test_unknown_block_field() -> None:
    data = contract_genome()
    data["blocks"][0]["dilation"] = 2
    err = refuse(data)
    assert err.field == "blocks[0].dilation"
    assert err.value == 2
    assert "is not a block field" in str(err)


@pytest.mark.parametrize("blocks", [{"0": {}}, "e10_k2_s2_hs_f20", 3, None])
def test_blocks_not_a_list(blocks: object) -> None:
    data = contract_genome()
    data["blocks"] = blocks
    err = refuse(data)
    assert err.field == "blocks"
    assert "must be a list of blocks" in str(err)
    assert repr(blocks) in str(err)


@pytest.mark.parametrize("block", [[10, 2, 2, "relu6", 20], "block", 7, None])
def test_block_not_an_object(block: object) -> None:
    data = contract_genome()
    data["blocks"][1] = block
    err = refuse(data)
    assert err.field == "blocks[1]"
    assert "must be an object" in str(err)
    assert repr(block) in str(err)


@pytest.mark.parametrize("data", [[], "genome", 46, None])
def test_genome_not_an_object(data: object) -> None:
    err = refuse(data)
    assert err.field == "genome"
    assert "must be a JSON object" in str(err)


@pytest.mark.parametrize("n_stride2", [0, 1])
def test_fewer_than_two_stride2_blocks(n_stride2: int) -> None:
    data = contract_genome()
    for b in data["blocks"]:
        b["stride"] = 1
    for b in data["blocks"][:n_stride2]:
        b["stride"] = 2
    err = refuse(data)
    assert err.field == "blocks"
    assert f"{n_stride2} stride-2 block(s)" in str(err)
    assert "at least 2 blocks with stride 2" in str(err)


def test_empty_block_list_is_refused_for_its_stride2_blocks() -> None:
    data = contract_genome()
    data["blocks"] = []
    err = refuse(data)
    assert err.field == "blocks"
    assert "0 stride-2 block(s)" in str(err)


def test_too_many_blocks() -> None:
    data = contract_genome()
    data["blocks"] = data["blocks"] * 100
    err = refuse(data)
    assert err.field == "blocks"
    assert "at most 256" in str(err)


def test_first_offending_block_is_named() -> None:
    data = contract_genome()
    data["blocks"][1]["kernel_size"] = 0
    data["blocks"][2]["kernel_size"] = 0
    assert refuse(data).field == "blocks[1].kernel_size"


def test_genome_error_is_a_value_error_with_field_value_reason() -> None:
    err = GenomeError("blocks[3].stride", 3, "must be 1 or 2")
    assert isinstance(err, ValueError)
    assert (err.field, err.value, err.reason) == ("blocks[3].stride", 3, "must be 1 or 2")
    assert str(err) == "blocks[3].stride: must be 1 or 2 (got 3)"


def test_direct_construction_validates_too() -> None:
    with pytest.raises(GenomeError) as info:
        Block(expand_filters=8, kernel_size=3, stride=3, activation="relu6", filters=8)
    assert info.value.field == "block.stride"
    block = Block(expand_filters=8, kernel_size=3, stride=2, activation="relu6", filters=8)
    with pytest.raises(GenomeError) as info:
        Genome(input_size=32, head_filters=4, blocks=(block,))
    assert info.value.field == "blocks"
    with pytest.raises(GenomeError) as info:
        Genome(input_size=32, head_filters=4, blocks=(block, {"stride": 2}))  # type: ignore[arg-type]
    assert info.value.field == "blocks[1]"
    with pytest.raises(GenomeError) as info:
        Genome.from_dict(contract_genome()).replace(input_size=0)
    assert info.value.field == "input_size"


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("", "canonical"),
        ("x46_h10/e10_k2_s2_hs_f20/e26_k6_s2_r6_f40", "canonical"),
        ("i46_h10/e10_k2_s2_xx_f20/e26_k6_s2_r6_f40", "canonical.blocks[0]"),
        ("i46_h10/e10_k2_s2_hs_f20/e26_k6_s2_r6", "canonical.blocks[1]"),
        ("i46_h10/e10_k2_s2_hs_f20/", "canonical.blocks[1]"),
        ("i46_h10/e10_k2_s3_hs_f20/e26_k6_s2_r6_f40", "block.stride"),
        ("i46_h10/e10_k2_s1_hs_f20/e26_k6_s2_r6_f40", "blocks"),
    ],
)
def test_bad_canonical_form(text: str, field: str) -> None:
    with pytest.raises(GenomeError) as info:
        Genome.from_canonical(text)
    assert info.value.field == field


@pytest.mark.parametrize("text", ["{", '{"input_size": 46,}', "", "[" * 100_000 + "]" * 100_000])
def test_from_json_refuses_bad_json_as_genome_error(text: str) -> None:
    with pytest.raises(GenomeError) as info:
        Genome.from_json(text)
    assert info.value.field == "genome"
