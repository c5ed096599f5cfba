"""The README and docs/ hold together: every relative link lands on a file (and heading), every docs
page is linked from the README, the README shows the exact command CI runs, and every test file
named anywhere exists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [README, *DOCS]

_FENCE = re.compile(r"^```.*?^```[ \t]*$", re.M | re.S)
_CODE_SPAN = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_HEADING = re.compile(r"^#{1,6}[ \t]+(.+?)[ \t]*#*[ \t]*$", re.M)


def prose(text: str) -> str:
    """The markdown outside code blocks and code spans, where a link is a link."""
    return _CODE_SPAN.sub("", _FENCE.sub("", text))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = heading.replace("`", "").strip().lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every heading anchor of a page; a repeated heading gets -1, -2, ... as on GitHub."""
    seen: dict[str, int] = {}
    out = set()
    for match in _HEADING.finditer(_FENCE.sub("", page.read_text(encoding="utf-8"))):
        base = slug(match.group(1))
        count = seen.get(base, 0)
        seen[base] = count + 1
        out.add(base if count == 0 else f"{base}-{count}")
    return out


def relative_links(page: Path) -> list[str]:
    targets = _LINK.findall(prose(page.read_text(encoding="utf-8")))
    return [t for t in targets if not re.match(r"^[a-z][a-z0-9+.-]*:", t)]  # http:, https:, mailto:


def name(page: Path) -> str:
    return str(page.relative_to(ROOT))


def test_that_the_slug_follows_github() -> None:
    assert slug("The demo: `make demo` = `lejon demo`") == "the-demo-make-demo--lejon-demo"
    assert slug("Loop latency: sample → motor command") == "loop-latency-sample--motor-command"
    assert slug("Zenoh alone, no lejON code") == "zenoh-alone-no-lejon-code"


def test_that_links_in_code_are_not_links() -> None:
    text = "[a](one.md) `[b](two.md)`\n```\n[c](three.md)\n```\n[d](https://zenoh.io)"
    assert _LINK.findall(prose(text)) == ["one.md", "https://zenoh.io"]


@pytest.mark.parametrize("page", PAGES, ids=name)
def test_that_every_relative_link_points_at_an_existing_file_and_heading(page: Path) -> None:
    broken = []
    for target in relative_links(page):
        path, _, fragment = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.is_file():
            broken.append(f"{target}: no file {file}")
        elif fragment and file.suffix == ".md" and fragment not in anchors(file):
            broken.append(f"{target}: no heading #{fragment} in {name(file)}")
    assert broken == []


def test_that_the_readme_links_every_docs_page_and_each_page_links_back() -> None:
    assert DOCS, "docs/ has no pages"
    linked = {(ROOT / t.partition("#")[0]).resolve() for t in relative_links(README)}
    assert [name(p) for p in DOCS if p.resolve() not in linked] == []
    assert [name(p) for p in DOCS if "../README.md" not in relative_links(p)] == []


def ci_commands() -> list[str]:
    """What `.ci/run` runs, beyond its shell set-up (shebang, comments, `set`, `cd`)."""
    lines = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    return [
        line.strip() for line in lines if line.strip() and not line.lstrip().startswith(("#", "set ", "cd "))
    ]


def test_that_the_readme_shows_the_exact_command_ci_runs() -> None:
    commands = ci_commands()
    assert commands, ".ci/run runs no command"
    blocks = re.findall(r"^```sh\n(.*?)^```", README.read_text(encoding="utf-8"), re.M | re.S)
    shown = {line.split("#")[0].strip() for block in blocks for line in block.splitlines()}
    assert [c for c in commands if c not in shown] == []


_TEST_PATH = re.compile(r"(?<![\w/.])tests/[\w/]+\.py\b")
NAMING = [*PAGES, *sorted((ROOT / "tests").rglob("*.py")), ROOT / "pyproject.toml", ROOT / "Makefile"]


def test_that_every_test_file_named_in_the_docs_the_tests_and_the_build_exists() -> None:
    named = {
        (name(page), path) for page in NAMING for path in _TEST_PATH.findall(page.read_text(encoding="utf-8"))
    }
    assert len(named) > 40  # the docs, pyproject.toml's mutmut judges and the tests' own pointers
    assert sorted((page, path) for page, path in named if not (ROOT / path).is_file()) == []
