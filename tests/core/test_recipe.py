"""The training recipe: one type, its defaults and bounds, and what the dedup cache keys on."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from core.recipe import DEFAULT_RECIPE, Recipe


def test_defaults_and_json_round_trip():
    assert DEFAULT_RECIPE.model_dump() == {"epochs": 10, "batch_size": 64, "lr": 0.001, "patience": 3,
                                           "penalty": "accuracy", "seed": 0, "val_fraction": 0.15,
                                           "final_epochs": 100}
    assert Recipe.model_validate(DEFAULT_RECIPE.model_dump(mode="json")) == DEFAULT_RECIPE
    assert Recipe.model_validate({"epochs": 3}).epochs == 3


def test_a_childs_training_excludes_the_final_epochs():
    assert "final_epochs" not in DEFAULT_RECIPE.child_training()
    assert Recipe(final_epochs=5).child_training() == Recipe(final_epochs=50).child_training()
    assert Recipe(seed=1).child_training() != Recipe(seed=2).child_training()


@pytest.mark.parametrize(
    ("data", "field"),
    [({"epochs": 0}, "epochs"), ({"epochs": 2.0}, "epochs"), ({"penalty": "f1"}, "penalty"), ({"lr": "fast"}, "lr"),
     ({"lr": 0}, "lr"), ({"warmup": 1}, "warmup"), ({"val_fraction": 1.0}, "val_fraction"),
     ({"batch_size": True}, "batch_size"), ({"batch_size": 1}, "batch_size"), ({"final_epochs": 0}, "final_epochs")],
)
def test_bad_fields_are_refused_by_name(data, field):
    with pytest.raises(ValidationError) as raised:
        Recipe.model_validate(data)
    assert [e["loc"] for e in raised.value.errors()] == [(field,)]


def test_a_recipe_is_frozen():
    with pytest.raises(ValidationError):
        DEFAULT_RECIPE.epochs = 3  # type: ignore[misc]
