import io
import json

import numpy as np
import onnx
import pytest
from PIL import Image

from core.artifacts import ARTIFACT_FILES, REQUIRED_ARTIFACTS
from core.datasets.catalog import DatasetSpec
from core.recipe import Recipe
from search_space.arena import predicted_arena_bytes
from search_space.cost import genome_cost
from search_space.genome import Genome
from tests.worker.fixtures import TINY_GENOME
from worker.final import score_predictions, train_final_model

TINY = DatasetSpec("syn-tiny", "synthetic", options={"n_images": 60})


def test_final_training_writes_every_artifact(tmp_path):
    seen = []
    out = train_final_model(Genome.from_dict(TINY_GENOME), TINY, Recipe(batch_size=16, final_epochs=2),
                            tmp_path / "run", cache_dir=tmp_path / "cache",
                            progress=lambda e, loss, accuracy: seen.append(e))
    assert [e for e in seen] == [1, 2]
    run_dir = tmp_path / "run"
    assert sorted(p.name for p in run_dir.iterdir()) == sorted(f.name for f in ARTIFACT_FILES.values())
    for kind, file in ARTIFACT_FILES.items():  # the result carries the bytes of every file, for the store
        assert out.artifacts[kind] == (run_dir / file.name).read_bytes(), kind
    metrics = json.loads(out.artifacts["metrics"])
    assert metrics == out.metrics
    assert set(metrics["test_accuracy"]) == {"background", "grasp", "dont_grasp", "mean"}
    assert set(metrics["test_weighted_f"]) == {"background", "grasp", "dont_grasp", "mean"}
    assert metrics["epochs_run"] == 2 and metrics["n_test"] > 0 and metrics["onnx"]["max_abs_diff"] <= 1e-4
    for key in ("barycenter_x", "barycenter_y", "width", "height", "orientation_degrees"):
        assert {"mean", "standard_error", "count"} <= set(metrics["grasp_descriptors"][key])
    model = onnx.load_model_from_string(out.artifacts["onnx"])
    (inp,) = model.graph.input
    assert inp.name == "input"
    dims = [d.dim_value for d in inp.type.tensor_type.shape.dim]
    assert dims[1:] == [3, 32, 32]
    with Image.open(io.BytesIO(out.artifacts["overlay"])) as img:
        assert img.size[0] == 4 * 128 and img.size[1] % 128 == 0
    # the TFLite stage: both files, measured by TFLM on every test crop, beside the predicted figures
    tflite = metrics["tflite"]
    assert tflite["status"] == "exported", tflite
    assert tflite["fp32_max_abs_diff"] <= 1e-4 and tflite["tflm_test_crops"] == metrics["n_test"]
    cost = genome_cost(Genome.from_dict(TINY_GENOME))
    genome = Genome.from_dict(TINY_GENOME)
    assert tflite["predicted"] == {"peak_ram_bytes": cost.peak_ram_bytes, "flash_bytes": cost.flash_bytes,
                                   "fp32_arena_bytes": predicted_arena_bytes(genome, "fp32"),
                                   "int8_arena_bytes": predicted_arena_bytes(genome, "int8")}
    for precision, kind in (("fp32", "tflite"), ("int8", "tflite_int8")):
        measured = tflite["measured"][precision]
        assert measured["flash_bytes"] == len(out.artifacts[kind])
        assert measured["arena_bytes"] == tflite[precision]["arena_head_bytes"] + tflite[precision]["arena_tail_bytes"]
        assert measured["arena_bytes"] == pytest.approx(predicted_arena_bytes(genome, precision), rel=0.01)
        assert set(tflite[precision]["test_accuracy"]) == {"background", "grasp", "dont_grasp", "mean"}
    # TFLM's fp32 run of the same weights scores what PyTorch scored
    assert tflite["fp32"]["test_accuracy"] == pytest.approx(metrics["test_accuracy"], abs=1e-3)


def test_a_worker_without_the_tflite_extra_records_why(tmp_path, monkeypatch):
    """The final model stands with its PyTorch and ONNX files; the reason is recorded, not hidden."""
    import worker.tflite

    def unavailable(*args, **kwargs):
        raise worker.tflite.TFLiteUnavailable("TensorFlow Lite export needs the tflite extra: "
                                              "pip install 'affnas[tflite]'")

    monkeypatch.setattr(worker.tflite, "export_tflite", unavailable)
    out = train_final_model(Genome.from_dict(TINY_GENOME), TINY, Recipe(batch_size=16, final_epochs=1),
                            tmp_path / "run", cache_dir=tmp_path / "cache")
    assert out.metrics["tflite"] == {"status": "unavailable", "reason": "TensorFlow Lite export needs the tflite "
                                     "extra: pip install 'affnas[tflite]'"}
    assert set(out.artifacts) == REQUIRED_ARTIFACTS
    assert not (tmp_path / "run" / "model.tflite").exists()


def test_perfect_predictions_score_one():
    t = np.zeros((3, 16, 16), np.uint8)
    t[:, 4:12, 2:8] = 1
    t[:, 4:12, 8:14] = 2
    m = score_predictions(t, t.copy())
    assert m["test_accuracy"]["mean"] == 1.0 and m["test_miou"] == 1.0
    assert m["test_weighted_f"]["grasp"] == pytest.approx(1.0)
    assert m["grasp_descriptors"]["barycenter_x"]["mean"] == 0.0
    assert m["grasp_descriptors"]["width"]["mean"] == 0.0
