"""The dataset catalog: which datasets a search may name, and where their files are.

`synthetic` is built in (a seeded procedural generator, no files). Every other dataset
is a directory ``<data dir>/datasets/<name>/`` holding a ``dataset.json`` manifest::

    {"kind": "umd", "path": "/data/umd/part-affordance-dataset", "options": {}}

``kind`` is one of :data:`DATASET_KINDS`; ``path`` is the dataset's root in its
published layout (default: the manifest's own directory; a relative path is taken from
it). Optional keys: ``team_id``, the team that uploaded the dataset (``POST /datasets``):
only that team lists and uses it, while a manifest without one (``affnas dataset add``)
is public, like the built-in ``synthetic``; ``counts`` and ``class_balance``, measured
when the files were checked (:mod:`core.datasets.check`). This module is torch-free: the
API lists and validates datasets with it, the worker resolves them with it.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from core.datasets.splits import DEFAULT_TEST_FRACTION, split_counts
from search_space.classes import CLASS_NAMES

DATASET_KINDS: tuple[str, ...] = ("synthetic", "umd", "iit_aff", "folder")
SYNTHETIC = "synthetic"
MANIFEST = "dataset.json"
_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class DatasetSpec:
    name: str
    kind: str
    path: Path | None = None
    options: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "path": str(self.path) if self.path else None,
                "options": dict(self.options)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DatasetSpec:
        path = data.get("path")
        return cls(name=data["name"], kind=data["kind"], path=Path(path) if path else None,
                   options=dict(data.get("options") or {}))


BUILTIN: dict[str, DatasetSpec] = {SYNTHETIC: DatasetSpec(SYNTHETIC, "synthetic")}
COUNT_KEYS: tuple[str, ...] = ("images", "train", "val", "test")
SYNTHETIC_IMAGES = 3000
"""``n_images`` of a synthetic dataset without that option (``worker.datasets.synthetic``)."""
SYNTHETIC_GENERATOR_VERSION = 3
"""The version of ``worker.datasets.synthetic``'s generator: bump it whenever the generated images change.

Part of the pool cache's fingerprint and of a synthetic dataset's snapshot
(:mod:`core.datasets.snapshot`); it lives here so that the API computes the snapshot without the worker."""


@dataclass(frozen=True)
class CatalogEntry:
    """A dataset as the catalog lists it: what a search resolves (``spec``), who may see it, what it holds.

    ``team_id`` is the owning team (``None``: every team). ``counts`` (source ``images``, and
    object crops per split: ``train``, ``val``, ``test``) and ``class_balance`` (share of
    mask pixels per class) are ``None`` when they were never measured.
    """

    spec: DatasetSpec
    team_id: int | None = None
    counts: dict[str, int] | None = None
    class_balance: dict[str, float] | None = None

    def visible_to(self, team_id: int | None) -> bool:
        return self.team_id is None or self.team_id == team_id


class UnknownDatasetError(LookupError):
    def __init__(self, name: str, known: list[str]) -> None:
        self.name = name
        self.known = known
        super().__init__(f"dataset: unknown dataset {name!r}; known: {', '.join(known)}")


class CatalogError(ValueError):
    """A manifest that cannot be read or names an unknown kind; the message names the file."""


def read_entry(directory: Path) -> CatalogEntry:
    """The catalog entry of the manifest in ``directory`` (named after the directory); :class:`CatalogError` if bad."""
    manifest = directory / MANIFEST
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise CatalogError(f"{manifest}: cannot read dataset manifest ({exc})") from None
    if not isinstance(data, dict):
        raise CatalogError(f"{manifest}: must be a JSON object with kind, path and options")
    kind = data.get("kind")
    if kind not in DATASET_KINDS:
        raise CatalogError(f"{manifest}: kind must be one of {', '.join(DATASET_KINDS)} (got {kind!r})")
    raw_path = data.get("path")
    path = Path(raw_path).expanduser() if raw_path else directory
    if not path.is_absolute():
        path = (directory / path).resolve()
    options = data.get("options") or {}
    if not isinstance(options, dict):
        raise CatalogError(f"{manifest}: options must be a JSON object")
    team_id = data.get("team_id")
    if team_id is not None and (isinstance(team_id, bool) or not isinstance(team_id, int)):
        raise CatalogError(f"{manifest}: team_id must be an integer or null (got {team_id!r})")
    spec = DatasetSpec(name=directory.name, kind=kind, path=None if kind == "synthetic" else path, options=options)
    counts = _stats(data.get("counts"), COUNT_KEYS, int)
    if counts is None and kind == "synthetic":
        counts = synthetic_counts(options)
    return CatalogEntry(spec, team_id, counts, _stats(data.get("class_balance"), CLASS_NAMES, float))


def _stats(value: Any, keys: tuple[str, ...], kind: type) -> Any:
    """``value`` when it is an object of numbers under exactly ``keys`` (else ``None``: not measured)."""
    if not isinstance(value, dict) or set(value) != set(keys):
        return None
    if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value.values()):
        return None
    return {k: kind(value[k]) for k in keys}


def synthetic_counts(options: dict[str, Any]) -> dict[str, int] | None:
    """Images and crops per split of a synthetic dataset (one tool per image, each image its own group)."""
    n_images = options.get("n_images", SYNTHETIC_IMAGES)
    test_fraction = options.get("test_fraction", DEFAULT_TEST_FRACTION)
    if isinstance(n_images, bool) or not isinstance(n_images, int) or not 10 <= n_images <= 100_000:
        return None  # not counted: the worker validates the options (and counts above 100,000 would be slow here)
    if isinstance(test_fraction, bool) or not isinstance(test_fraction, (int, float)) or not 0 < test_fraction < 1:
        return None
    test_seed = options.get("test_seed", 0)
    return _split_counts(n_images, float(test_fraction), test_seed if isinstance(test_seed, int) else 0)


@lru_cache(maxsize=16)
def _split_counts(n_images: int, test_fraction: float, test_seed: int) -> dict[str, int]:
    from core.recipe import DEFAULT_RECIPE

    per_group = {str(i): 1 for i in range(n_images)}
    splits = split_counts(per_group, test_fraction, test_seed, DEFAULT_RECIPE.val_fraction, DEFAULT_RECIPE.seed)
    return {"images": n_images, **splits}


def catalog_entries(datasets_dir: Path, *, team_id: int | None = None, every_team: bool = False) -> list[CatalogEntry]:
    """The built-in datasets and every valid manifest under ``datasets_dir`` that the asker sees, by name.

    The asker is a team (``team_id``: the public datasets and its own), nobody in particular
    (the default: public datasets only), or the operator (``every_team``: all of them).
    """
    found = {name: _read_builtin(spec) for name, spec in BUILTIN.items()}
    if datasets_dir.is_dir():
        for directory in sorted(datasets_dir.iterdir()):
            if (directory / MANIFEST).is_file() and _NAME.match(directory.name) and directory.name not in BUILTIN:
                entry = read_entry(directory)
                if every_team or entry.visible_to(team_id):
                    found[directory.name] = entry
    return [found[name] for name in sorted(found)]


def _read_builtin(spec: DatasetSpec) -> CatalogEntry:
    return CatalogEntry(spec, counts=synthetic_counts(spec.options) if spec.kind == "synthetic" else None)


def list_datasets(datasets_dir: Path, *, team_id: int | None = None, every_team: bool = False) -> list[DatasetSpec]:
    """The specs of :func:`catalog_entries` (same askers)."""
    return [entry.spec for entry in catalog_entries(datasets_dir, team_id=team_id, every_team=every_team)]


def get_dataset(name: str, datasets_dir: Path, *, team_id: int | None = None, every_team: bool = False) -> DatasetSpec:
    """The dataset ``name`` as the asker sees it (see :func:`catalog_entries`).

    Another team's dataset is unknown to the asker: :class:`UnknownDatasetError`, listing
    only the names it may use.
    """
    if name in BUILTIN:
        return BUILTIN[name]
    directory = datasets_dir / name
    if _NAME.match(name) and (directory / MANIFEST).is_file():
        entry = read_entry(directory)
        if every_team or entry.visible_to(team_id):
            return entry.spec
    known = [d.name for d in list_datasets(datasets_dir, team_id=team_id, every_team=every_team)]
    raise UnknownDatasetError(name, known)


def check_name(name: str) -> None:
    """A :class:`CatalogError` unless ``name`` may name a new dataset (the built-ins' names are taken)."""
    if not _NAME.match(name):
        raise CatalogError(f"name: {name!r} must be 1-64 lowercase letters, digits, '.', '_' or '-'")
    if name in BUILTIN:
        raise CatalogError(f"name: {name!r} is a built-in dataset")


def name_taken(name: str, datasets_dir: Path) -> bool:
    """Whether ``name`` is a built-in dataset or anything under ``datasets_dir`` (any team's)."""
    return name in BUILTIN or (datasets_dir / name).exists()


def write_manifest(directory: Path, manifest: dict[str, Any]) -> None:
    """``directory/dataset.json``, written whole (a temporary file renamed into place)."""
    partial = directory / f".{MANIFEST}.tmp"
    partial.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    partial.replace(directory / MANIFEST)


def register_dataset(
    name: str, kind: str, path: Path | None, datasets_dir: Path, options: dict[str, Any] | None = None,
    stats: tuple[dict[str, int], dict[str, float]] | None = None,
) -> DatasetSpec:
    """Write ``<datasets_dir>/<name>/dataset.json`` (public); refuses bad names, kinds and missing paths.

    ``stats`` is the ``(counts, class_balance)`` measured by :func:`core.datasets.check.check_dataset`.
    """
    check_name(name)
    if kind not in DATASET_KINDS:
        raise CatalogError(f"kind: must be one of {', '.join(DATASET_KINDS)} (got {kind!r})")
    if kind != "synthetic":
        if path is None:
            raise CatalogError(f"path: a {kind} dataset needs the directory of its files")
        path = path.expanduser().resolve()
        if not path.is_dir():
            raise CatalogError(f"path: {path} is not a directory")
    directory = datasets_dir / name
    directory.mkdir(parents=True, exist_ok=True)
    manifest: dict[str, Any] = {"kind": kind, "path": str(path) if path else None, "options": options or {}}
    if stats is not None:
        manifest["counts"], manifest["class_balance"] = stats
    write_manifest(directory, manifest)
    return read_entry(directory).spec
