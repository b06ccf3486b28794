"""Every document the code and the docs point at is in the repository (a clone has no more)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = re.compile(r"(?<![/\w])docs/[A-Za-z0-9_.-]+\.(?:md|png|py|svg)")
"""A path in this repository's docs/ (not one inside another project's tree)."""


def test_every_referenced_document_exists():
    sources = [ROOT / "README.md", *ROOT.glob("docs/*.md"), *ROOT.glob("drake_imit/*.py"),
               *ROOT.glob("models/*.urdf"), *ROOT.glob("tests/*.py")]  # fmt: skip
    referenced = {
        (source.name, name)
        for source in sources
        for name in REFERENCE.findall(source.read_text(encoding="utf-8"))
    }
    assert any(name == "docs/design.md" for _, name in referenced)
    missing = sorted((where, name) for where, name in referenced if not (ROOT / name).is_file())
    assert not missing, missing


def test_no_document_outside_the_repository_is_cited():
    """The shared folder of the developers' workplace is not part of a clone."""
    for source in [ROOT / "README.md", *ROOT.glob("drake_imit/*.py"), *ROOT.glob("docs/*.md")]:
        text = source.read_text(encoding="utf-8")
        assert "shared/" not in text and "DESIGN.md" not in text, source.name
