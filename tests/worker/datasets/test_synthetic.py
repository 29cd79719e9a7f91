import numpy as np
import pytest

from core.datasets.catalog import DatasetSpec
from worker.datasets import DatasetError, load_splits
from worker.datasets.synthetic import generate_image, list_items
from worker.metrics import confusion_matrix, per_class_accuracy


def test_generation_is_deterministic_per_seed():
    a = [it.load()[0] for it in list_items({"n_images": 12, "seed": 4})]
    b = [it.load()[0] for it in list_items({"n_images": 12, "seed": 4})]
    c = [it.load()[0] for it in list_items({"n_images": 12, "seed": 5})]
    assert all(np.array_equal(x.image, y.image) and np.array_equal(x.mask, y.mask) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0].image, c[0].image)


def test_every_image_has_a_handle_and_a_part():
    for i in range(60):
        image, mask = generate_image(np.random.default_rng((0, i)), 96)
        assert image.shape == (96, 96, 3) and image.dtype == np.uint8
        counts = np.bincount(mask.ravel(), minlength=3)
        assert counts[1] > 20 and counts[2] > 20, i


def test_colour_does_not_give_the_class_away():
    """Mean colours of grasp and dont_grasp pixels are drawn from the same distribution."""
    grasp, part = [], []
    for i in range(200):
        image, mask = generate_image(np.random.default_rng((1, i)), 64)
        grasp.append(image[mask == 1].mean(axis=0))
        part.append(image[mask == 2].mean(axis=0))
    assert np.abs(np.mean(grasp, axis=0) - np.mean(part, axis=0)).max() < 12


def test_majority_class_predictor_scores_zero_on_grasp(tmp_path):
    spec = DatasetSpec("syn-small", "synthetic", options={"n_images": 300})
    splits = load_splits(spec, 32, cache_dir=tmp_path)
    masks = np.asarray(splits.val.masks)
    shares = np.bincount(masks.ravel(), minlength=3) / masks.size
    majority = int(shares.argmax())
    assert majority == 0 and shares[1] > 0.04 and shares[2] > 0.1
    acc = per_class_accuracy(confusion_matrix(masks, np.full_like(masks, majority)))
    assert acc["grasp"] == 0.0 and acc["dont_grasp"] == 0.0 and acc["mean"] == pytest.approx(1 / 3)


def test_bad_options():
    with pytest.raises(DatasetError, match="n_images"):
        list_items({"n_images": "many"})
