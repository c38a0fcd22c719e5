"""Citations of the docs pages resolve, and nothing cites notes the repository does not hold."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CITED = re.compile(r"(errata|coefficients|model)\.md#([A-Za-z0-9_-]+)")


def _sources() -> list[Path]:
    files = [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    for folder in ("auvtune", "tests", "bench", "configs"):
        files += [p for p in (ROOT / folder).rglob("*") if p.suffix in {".py", ".toml", ".md"}]
    return files


def _anchors(page: Path) -> set[str]:
    """Explicit ``<a id>`` anchors and GitHub's heading slugs of a Markdown page."""
    text = page.read_text(encoding="utf-8")
    anchors = set(re.findall(r'<a id="([^"]+)"></a>', text))
    for heading in re.findall(r"^#+ (.+)$", text, flags=re.MULTILINE):
        slug = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        anchors.add(slug)
    return anchors


def test_every_cited_section_of_the_docs_exists():
    anchors = {name: _anchors(ROOT / "docs" / f"{name}.md")
               for name in ("errata", "coefficients", "model")}
    cited = {(path.relative_to(ROOT).as_posix(), page, anchor)
             for path in _sources()
             for page, anchor in CITED.findall(path.read_text(encoding="utf-8"))}
    assert len(cited) > 20  # the model's modules, the vehicle file and the tests cite them
    missing = sorted(c for c in cited if c[2] not in anchors[c[1]])
    assert missing == []


def test_nothing_cites_notes_outside_the_repository():
    pattern = re.compile(r"model-notes|(?<!docs/)(?<![\w/])parameters\.md|erratum \d",
                         flags=re.IGNORECASE)
    hits = [path.relative_to(ROOT).as_posix() for path in _sources()
            if path.name != "test_docs_citations.py" and pattern.search(
                path.read_text(encoding="utf-8"))]
    assert hits == []
