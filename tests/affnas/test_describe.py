"""`affnas describe GENOME.json` (CONTRACT §3), run as the real console script."""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from affnas.describe import describe_genome
from search_space.cost import genome_cost
from search_space.devices import STM32F746G_DISCO
from search_space.genome import Genome
from search_space.space import in_search_space, random_genome
from testkit.genomes import CONTRACT_GENOME, contract_genome

ROOT = Path(__file__).resolve().parents[2]
AFFNAS = [sys.executable, "-m", "affnas"]
CONTRACT_KEYS = {
    "flops",
    "params",
    "predicted_latency_s",
    "flash_bytes",
    "peak_ram_bytes",
    "fits_internal_memory",
    "mask_size",
    "canonical",
    "hash",
    "in_search_space",
}


def run(*args: str | Path, script: list[str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*(script or AFFNAS), *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=120, check=False
    )


def write(tmp_path: Path, data: object, name: str = "genome.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data), encoding="utf-8")
    return path


def expected_output(g: Genome) -> dict[str, Any]:
    cost = genome_cost(g)
    return {
        "flops": cost.flops,
        "params": cost.params,
        "predicted_latency_s": cost.flops / 1e6 * 0.054 + 0.2648,
        "flash_bytes": 4 * cost.params,
        "peak_ram_bytes": cost.peak_ram_bytes,
        "fits_internal_memory": cost.peak_ram_bytes <= 320 * 1024 and 4 * cost.params <= 1024 * 1024,
        "mask_size": cost.mask_size,
        "canonical": g.canonical(),
        "hash": g.hash(),
        "in_search_space": in_search_space(g),
    }


def check_contract_output(stdout: str, g: Genome) -> dict[str, Any]:
    lines = stdout.strip().splitlines()
    assert len(lines) == 1, stdout
    out = json.loads(lines[0])
    assert set(out) >= CONTRACT_KEYS
    expected = expected_output(g)
    for key in CONTRACT_KEYS - {"predicted_latency_s"}:
        assert out[key] == expected[key], key
        assert type(out[key]) is type(expected[key]), key
    assert out["predicted_latency_s"] == pytest.approx(expected["predicted_latency_s"], rel=1e-12)
    return out


def test_describe_the_contract_example(tmp_path: Path) -> None:
    result = run("describe", write(tmp_path, CONTRACT_GENOME))
    assert result.returncode == 0, result.stderr
    g = Genome.from_dict(CONTRACT_GENOME)
    out = check_contract_output(result.stdout, g)
    assert out["canonical"] == "i46_h10/e10_k2_s2_hs_f20/e34_k4_s1_hs_f24/e26_k6_s2_r6_f40"
    assert out["mask_size"] == 23
    assert out["in_search_space"] is True
    assert out["fits_internal_memory"] is True


def test_describe_through_the_console_script(tmp_path: Path) -> None:
    script = Path(sys.executable).with_name("affnas")
    if not script.exists():
        pytest.skip("the affnas console script is not installed next to this interpreter")
    result = run("describe", write(tmp_path, CONTRACT_GENOME), script=[str(script)])
    assert result.returncode == 0, result.stderr
    check_contract_output(result.stdout, Genome.from_dict(CONTRACT_GENOME))


def test_describe_random_genomes_agrees_with_genome_cost(tmp_path: Path) -> None:
    rng = random.Random(3)
    for i in range(4):
        g = random_genome(rng)
        result = run("describe", write(tmp_path, g.to_dict(), f"g{i}.json"))
        assert result.returncode == 0, result.stderr
        check_contract_output(result.stdout, g)


def test_describe_a_genome_outside_the_search_space(tmp_path: Path) -> None:
    data = contract_genome()
    data["input_size"] = 96  # a valid network, outside the default space
    data["blocks"][0]["expand_filters"] = 300
    result = run("describe", write(tmp_path, data))
    assert result.returncode == 0, result.stderr
    out = check_contract_output(result.stdout, Genome.from_dict(data))
    assert out["in_search_space"] is False
    assert out["mask_size"] == 48


def test_describe_reports_a_network_that_does_not_fit(tmp_path: Path) -> None:
    # 64x64 input, a 256-wide first expansion: 3 + 256 channels of 64x64 floats alone exceed 320 KiB
    data = {
        "input_size": 64,
        "head_filters": 8,
        "blocks": [
            {"expand_filters": 256, "kernel_size": 3, "stride": 2, "activation": "relu6", "filters": 16},
            {"expand_filters": 16, "kernel_size": 3, "stride": 2, "activation": "relu6", "filters": 16},
        ],
    }
    result = run("describe", write(tmp_path, data))
    assert result.returncode == 0, result.stderr
    out = check_contract_output(result.stdout, Genome.from_dict(data))
    assert out["peak_ram_bytes"] > STM32F746G_DISCO.sram_bytes
    assert out["fits_internal_memory"] is False


def _broken(change: str) -> tuple[object, str]:
    data = contract_genome()
    if change == "stride3":
        data["blocks"][1]["stride"] = 3
        return data, "blocks[1].stride"
    if change == "missing_head":
        del data["head_filters"]
        return data, "head_filters"
    if change == "bool_input":
        data["input_size"] = True
        return data, "input_size"
    if change == "unknown_activation":
        data["blocks"][2]["activation"] = "gelu"
        return data, "blocks[2].activation"
    if change == "one_stride2":
        data["blocks"][2]["stride"] = 1
        return data, "blocks"
    if change == "unknown_field":
        data["blocks"][0]["groups"] = 2
        return data, "blocks[0].groups"
    if change == "blocks_not_a_list":
        data["blocks"] = {"first": data["blocks"][0]}
        return data, "blocks"
    if change == "not_an_object":
        return [1, 2, 3], "genome"
    raise AssertionError(change)


@pytest.mark.parametrize(
    "change",
    [
        "stride3",
        "missing_head",
        "bool_input",
        "unknown_activation",
        "one_stride2",
        "unknown_field",
        "blocks_not_a_list",
        "not_an_object",
    ],
)
def test_invalid_genome_exits_2_naming_the_field(tmp_path: Path, change: str) -> None:
    data, field = _broken(change)
    path = write(tmp_path, data)
    result = run("describe", path)
    assert result.returncode == 2
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    message = result.stderr.strip()
    assert len(message.splitlines()) == 1
    assert message.startswith(f"affnas describe: error: {path}: invalid genome: {field}: ")


def test_invalid_genome_message_shows_the_value(tmp_path: Path) -> None:
    data = contract_genome()
    data["blocks"][1]["stride"] = 3
    result = run("describe", write(tmp_path, data))
    assert result.returncode == 2
    assert "blocks[1].stride: must be 1 or 2 (got 3)" in result.stderr


def test_missing_file_exits_2(tmp_path: Path) -> None:
    result = run("describe", tmp_path / "nope.json")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "nope.json: no such genome file" in result.stderr


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "not valid JSON"),
        ('{"input_size": 46,}', "not valid JSON"),
        ("", "not valid JSON"),
        ("[" * 50_000 + "]" * 50_000, "nested too deeply"),
    ],
)
def test_invalid_json_exits_2(tmp_path: Path, text: str, message: str) -> None:
    result = run("describe", write(tmp_path, text))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert message in result.stderr


def test_a_directory_or_undecodable_file_exits_2(tmp_path: Path) -> None:
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    for path in (tmp_path, binary):
        result = run("describe", path)
        assert result.returncode == 2
        assert "Traceback" not in result.stderr
        assert "cannot read genome file" in result.stderr


def test_unknown_device_exits_2(tmp_path: Path) -> None:
    result = run("describe", write(tmp_path, CONTRACT_GENOME), "--device", "esp32")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "unknown device 'esp32'" in result.stderr


def test_describe_genome_function() -> None:
    g = Genome.from_dict(CONTRACT_GENOME)
    out = describe_genome(g)
    assert set(out) >= CONTRACT_KEYS
    assert out["device"] == "stm32f746g-disco"
    assert out["predicted_latency_s"] == STM32F746G_DISCO.predicted_latency_s(out["flops"])
    assert json.loads(json.dumps(out)) == out


def _imports_torch(code: str) -> bool:
    probe = f"import sys\n{code}\nprint('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip().splitlines()[-1] == "True"


def test_search_space_and_describe_do_not_import_torch(tmp_path: Path) -> None:
    assert not _imports_torch("import search_space")
    assert not _imports_torch(
        "import search_space, search_space.genome, search_space.space, search_space.mutation, "
        "search_space.cost, search_space.devices, search_space.resolve"
    )
    assert not _imports_torch("import affnas.describe, affnas.inputs, affnas.cli")
    path = write(tmp_path, CONTRACT_GENOME)
    # the whole `affnas describe` command, parser included, stays torch-free
    assert not _imports_torch(f"from affnas.cli import main\nassert main(['describe', {str(path)!r}]) == 0")
    # and the probe can tell: the builder does import torch
    assert _imports_torch("import search_space.build")
