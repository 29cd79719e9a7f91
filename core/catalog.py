"""The dataset catalog: which datasets a search may name, and where their files are.

`synthetic` is built in (a seeded procedural generator, no files). Every other dataset
is a directory ``<data dir>/datasets/<name>/`` holding a ``dataset.json`` manifest::

    {"kind": "umd", "path": "/data/umd/part-affordance-dataset", "options": {}}

``kind`` is one of :data:`DATASET_KINDS`; ``path`` is the dataset's root in its
published layout (default: the manifest's own directory). This module is torch-free:
the API lists and validates datasets with it, the worker resolves them with it.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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


class UnknownDatasetError(LookupError):
    def __init__(self, name: str, known: list[str]) -> None:
        self.name = name
        self.known = known
        super().__init__(f"dataset: unknown dataset {name!r}; known: {', '.join(known)}")


class CatalogError(ValueError):
    """A manifest that cannot be read or names an unknown kind; the message names the file."""


def _read_manifest(directory: Path) -> DatasetSpec:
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
    return DatasetSpec(name=directory.name, kind=kind, path=None if kind == "synthetic" else path, options=options)


def list_datasets(datasets_dir: Path) -> list[DatasetSpec]:
    """The built-in datasets, then every valid manifest under ``datasets_dir``, sorted by name."""
    found = dict(BUILTIN)
    if datasets_dir.is_dir():
        for directory in sorted(datasets_dir.iterdir()):
            if (directory / MANIFEST).is_file() and _NAME.match(directory.name) and directory.name not in BUILTIN:
                found[directory.name] = _read_manifest(directory)
    return [found[name] for name in sorted(found)]


def get_dataset(name: str, datasets_dir: Path) -> DatasetSpec:
    if name in BUILTIN:
        return BUILTIN[name]
    directory = datasets_dir / name
    if not _NAME.match(name) or not (directory / MANIFEST).is_file():
        raise UnknownDatasetError(name, [d.name for d in list_datasets(datasets_dir)])
    return _read_manifest(directory)


def register_dataset(
    name: str, kind: str, path: Path | None, datasets_dir: Path, options: dict[str, Any] | None = None
) -> DatasetSpec:
    """Write ``<datasets_dir>/<name>/dataset.json``; refuses bad names, kinds and missing paths."""
    if not _NAME.match(name):
        raise CatalogError(f"name: {name!r} must be 1-64 lowercase letters, digits, '.', '_' or '-'")
    if name in BUILTIN:
        raise CatalogError(f"name: {name!r} is a built-in dataset")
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
    manifest = {"kind": kind, "path": str(path) if path else None, "options": options or {}}
    (directory / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return _read_manifest(directory)
