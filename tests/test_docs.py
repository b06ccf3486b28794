"""Every document the code and the docs point at is in the repository (a clone has no more)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = re.compile(r"(?<![/\w])docs/[A-Za-z0-9_.-]+\.(?:md|png|py|svg)")
"""A path in this repository's docs/ (not one inside another project's tree)."""


def test_every_referenced_document_exists():
    sources = [ROOT / "README.md", *ROOT.glob("docs/*.md"), *ROOT.glob("drake_imit/**/*.py"),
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
    for source in [ROOT / "README.md", *ROOT.glob("drake_imit/**/*.py"), *ROOT.glob("docs/*.md")]:
        text = source.read_text(encoding="utf-8")
        assert "shared/" not in text and "DESIGN.md" not in text, source.name


README = ROOT / "README.md"
PAGES = sorted(ROOT.glob("docs/*.md"))
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
"""A Markdown link or image: ``[text](target)``, its target captured."""
FENCE = re.compile(r"^```.*?^```", flags=re.DOTALL | re.MULTILINE)


def _links(page: Path) -> list[str]:
    """The link targets of a Markdown page, outside its fenced code blocks."""
    return LINK.findall(FENCE.sub("", page.read_text(encoding="utf-8")))


def _anchors(page: Path) -> set[str]:
    """The anchors GitHub gives a page's headings (lower case, punctuation dropped,
    spaces to hyphens, a repeated one numbered -1, -2, ...)."""
    seen: dict[str, int] = {}
    anchors = set()
    for heading in re.findall(r"^#{1,6} +(.+?) *$", FENCE.sub("", page.read_text("utf-8")), re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        anchors.add(slug if slug not in seen else f"{slug}-{seen[slug]}")
        seen[slug] = seen.get(slug, 0) + 1
    return anchors


def _resolve(page: Path, target: str) -> tuple[Path, str]:
    """The file and the anchor a relative link of ``page`` points at."""
    path, _, anchor = target.partition("#")
    return ((page.parent / path).resolve() if path else page), anchor


def test_every_relative_link_of_the_readme_and_the_docs_resolves():
    broken = []
    for page in [README, *PAGES]:
        for target in _links(page):
            if re.match(r"[a-z]+:", target):  # https:, mailto: and the like
                continue
            path, anchor = _resolve(page, target)
            if not path.is_file():
                broken.append((page.name, target, "no such file"))
            elif anchor and path.suffix == ".md" and anchor not in _anchors(path):
                broken.append((page.name, target, "no such heading"))
    assert not broken, broken


def test_every_docs_page_is_linked_from_the_readme():
    linked = {_resolve(README, target)[0] for target in _links(README)}
    pages = [*PAGES, ROOT / "docs" / "results.schema.json"]
    assert len(PAGES) >= 10
    assert not [page.name for page in pages if page.resolve() not in linked]


def test_the_readme_is_a_front_door_under_200_lines():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) < 200
    assert "make run" in text and "make test" in text
