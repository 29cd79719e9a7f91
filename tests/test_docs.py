"""The docs' links work: every relative link in the README, BENCHMARKS.md and docs/ names a file that exists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "BENCHMARKS.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def relative_links(path: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)  # code blocks are not links
    return [target for target in LINK.findall(text) if "://" not in target and not target.startswith("#")]


@pytest.mark.parametrize("doc", DOCS, ids=[str(d.relative_to(ROOT)) for d in DOCS])
def test_relative_links_name_files_that_exist(doc):
    missing = [t for t in relative_links(doc) if not (doc.parent / t.split("#")[0]).exists()]
    assert missing == []


def test_the_design_notes_link_every_package():
    links = {t.rstrip("/") for t in relative_links(ROOT / "docs" / "DESIGN.md")}
    assert {f"../{package}" for package in ("core", "server", "worker", "search_space", "affnas")} <= links


def test_every_setting_is_documented_for_deployment():
    from core.settings import Settings

    text = (ROOT / "docs" / "deploy.md").read_text(encoding="utf-8")
    missing = [name for name in Settings.model_fields if f"`AFFNAS_{name.upper()}`" not in text]
    assert missing == []
