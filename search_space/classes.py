"""The segmentation classes, spelled once: their names by id (0, 1, 2), their count, and how pages label them.

Everything else derives from :data:`CLASS_NAMES`: the networks' output channels, the metrics,
the datasets' label ids, the dashboard (through the page's vocabulary) and the command line.
The typed records that carry one field per class (``core.results.ValAccuracy``, the API's
``ClassBalance``, the client's ``Accuracy``, the candidates' ``val_acc_*`` columns) cannot be
built from a tuple; ``tests/test_vocabulary.py`` checks that they name these classes exactly.
"""

from __future__ import annotations

CLASS_NAMES: tuple[str, ...] = ("background", "grasp", "dont_grasp")
"""The classes, by id."""
NUM_CLASSES = len(CLASS_NAMES)
BACKGROUND, GRASP, DONT_GRASP = range(NUM_CLASSES)
"""The class ids, in :data:`CLASS_NAMES`' order."""
MEAN = "mean"
"""The key of the mean over the classes, beside the per-class figures."""
ACCURACY_KEYS: tuple[str, ...] = (*CLASS_NAMES, MEAN)
"""The keys of a per-class accuracy: each class, then their mean."""
CLASS_LABELS: dict[str, str] = {CLASS_NAMES[BACKGROUND]: "background", CLASS_NAMES[GRASP]: "grasp",
                                CLASS_NAMES[DONT_GRASP]: "don't grasp"}
"""How pages and tables name each class."""
CLASS_SHORT_LABELS: dict[str, str] = {CLASS_NAMES[BACKGROUND]: "back.", CLASS_NAMES[GRASP]: "grasp",
                                      CLASS_NAMES[DONT_GRASP]: "don't gr."}
"""Their names in narrow table headers."""
