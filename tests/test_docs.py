"""The README and the docs site: the Quickstart's two commands, links and anchors that resolve,
the nav of mkdocs.yml, and a README short enough to read in two minutes."""

import re
import unicodedata
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
MAX_README_LINES = 200

FENCE = re.compile(r"^(```|~~~)")
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")  # [text](target), not images


def slug(heading: str) -> str:
    """A heading's anchor as mkdocs (Python-Markdown's toc) and GitHub make it: lower case,
    punctuation dropped, spaces to hyphens."""
    text = re.sub(r"`([^`]*)`", r"\1", heading)  # code spans keep their text
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # links keep their text
    text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def prose(path: Path) -> list[str]:
    """The lines of a Markdown file outside fenced code blocks."""
    lines, fenced = [], False
    for line in path.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line.strip()):
            fenced = not fenced
        elif not fenced:
            lines.append(line)
    return lines


def anchors(path: Path) -> set[str]:
    return {
        slug(m.group(2))
        for line in prose(path)
        if (m := re.match(r"^(#{1,6})\s+(.*?)\s*#*\s*$", line))
    }


def links(path: Path) -> list[str]:
    return [target for line in prose(path) for target in LINK.findall(line)]


def relative_md_links(path: Path) -> list[tuple[Path, str]]:
    """(target file, anchor or '') of each relative link to a .md file, or to a heading of
    this file itself (``#anchor``)."""
    out = []
    for target in links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, mailto:, ...
            continue
        file, _, anchor = target.partition("#")
        if not file:
            out.append((path, anchor))
        elif file.endswith(".md"):
            out.append(((path.parent / file).resolve(), anchor))
    return out


def nav_pages(nav) -> list[str]:
    """Every page file named in mkdocs.yml's nav (entries may nest)."""
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [p for item in nav for p in nav_pages(item)]
    if isinstance(nav, dict):
        return [p for value in nav.values() for p in nav_pages(value)]
    return []


def test_slug_is_mkdocs_and_githubs():
    assert slug("Sweeps on a laptop, a SLURM cluster or Ray") == (
        "sweeps-on-a-laptop-a-slurm-cluster-or-ray"
    )
    assert slug("Example: a reduced-scale Table 5.1") == "example-a-reduced-scale-table-51"
    assert slug("What `ctrl-bench` guarantees") == "what-ctrl-bench-guarantees"
    assert slug("CT-DQN's and CT-SAC's overhead") == "ct-dqns-and-ct-sacs-overhead"


def test_the_quickstart_is_make_demo_then_make_test():
    text = README.read_text(encoding="utf-8")
    section = re.search(r"^## Quickstart\s*$(.*?)(?=^## )", text, re.M | re.S)
    assert section, "README: no Quickstart section"
    block = re.search(r"```(?:bash|sh)?\n(.*?)```", section.group(1), re.S)
    assert block, "README: no code block in the Quickstart"
    commands = [
        line.split("#", 1)[0].strip() for line in block.group(1).splitlines() if line.strip()
    ]
    assert commands == ["make demo", "make test"]


def test_readme_links_to_docs_resolve():
    checked = 0
    for target, anchor in relative_md_links(README):
        if target == README.resolve():  # a heading of the README itself
            assert anchor in anchors(README), f"README: #{anchor} is no heading of README.md"
            continue
        assert target.is_file(), f"README links to {target.relative_to(ROOT)}, which is missing"
        assert target.parent == DOCS.resolve(), f"README links to {target} outside docs/"
        if anchor:
            assert anchor in anchors(target), (
                f"README: #{anchor} is no heading of {target.relative_to(ROOT)}"
            )
        checked += 1
    assert checked >= 8  # one link per docs page at least


def test_readme_links_every_docs_page():
    linked = {t.name for t, _ in relative_md_links(README) if t.parent == DOCS.resolve()}
    pages = {p.name for p in DOCS.glob("*.md")}
    assert pages <= linked, f"README links no {sorted(pages - linked)}"


@pytest.mark.parametrize("page", sorted(p.name for p in DOCS.glob("*.md")))
def test_links_between_docs_pages_resolve(page):
    path = DOCS / page
    for target, anchor in relative_md_links(path):
        assert target.is_file(), f"{page} links to {target}, which is missing"
        assert DOCS.resolve() in target.parents, f"{page} links outside docs/: {target}"
        if anchor:
            assert anchor in anchors(target), f"{page}: #{anchor} is no heading of {target.name}"
    for target in links(path):  # mkdocs --strict cannot resolve a file outside docs/
        assert not target.startswith(("../", "/")), f"{page} links outside docs/: {target}"


def test_mkdocs_nav_pages_exist():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    assert config["site_name"] == "ctrl-bench"
    assert config["theme"]["name"] == "material"
    pages = nav_pages(config["nav"])
    assert pages, "mkdocs.yml: empty nav"
    for page in pages:
        assert (DOCS / page).is_file(), f"mkdocs.yml's nav names docs/{page}, which is missing"
    assert sorted(pages) == sorted(p.name for p in DOCS.glob("*.md")), "a page not in the nav"


def test_readme_is_short():
    lines = README.read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_README_LINES, f"README.md has {lines} lines (at most {MAX_README_LINES})"
