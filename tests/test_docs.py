"""The README and docs/ hold together: every relative link lands on a file (and heading), every docs
page is linked from the README or the docs index and links back, every `lejon` command shown in a
shell block parses, the profile reference names every field, and the README shows the exact command
CI runs, and every test file
named anywhere exists."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import msgspec
import pytest

from schemas.profile import DriveParameters
from services.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
INDEX = ROOT / "docs" / "README.md"
DOCS = sorted(p for p in (ROOT / "docs").rglob("*.md") if p != INDEX)
PAGES = [README, INDEX, *DOCS]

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


def test_that_every_docs_page_is_linked_from_the_readme_or_the_index_and_links_back() -> None:
    assert DOCS, "docs/ has no pages"
    linked = {(p.parent / t.partition("#")[0]).resolve() for p in (README, INDEX) for t in relative_links(p)}
    assert INDEX.resolve() in linked
    assert [name(p) for p in DOCS if p.resolve() not in linked] == []
    home = {README.resolve(), INDEX.resolve()}
    back = [p for p in DOCS if not {(p.parent / t).resolve() for t in relative_links(p)} & home]
    assert [name(p) for p in back] == []


_OUTPUT = re.compile(r"^<!-- output: .*?^<!-- end output -->", re.M | re.S)
_NOT_OURS = re.compile(
    r"\bsessions? [0-9]|\b(this|another|other|the|a|on|in) branch(es)?\b|\bbranch(es)? [`'\"]?[a-z]+[0-9]"
    r"|\bengineers?\b|\bhelpers?'|\bissue ?#?[0-9]+|\bthe seed('s)?\b(?! ?[0-9])(?!-)",
    re.I,
)


def test_that_the_docs_speak_of_the_project_only() -> None:
    """No sessions, branches, engineers or issue numbers; the 2006 report is not "the seed".

    A command's printed output is quoted as it prints (between output markers)."""
    found = []
    for page in PAGES:
        text = _CODE_SPAN.sub("", _OUTPUT.sub("", page.read_text(encoding="utf-8")))
        flat = " ".join(text.split())
        found += [
            f"{name(page)}: ...{flat[m.start() - 40 : m.end() + 20]!r}" for m in _NOT_OURS.finditer(flat)
        ]
    assert found == []


def test_that_the_words_are_caught() -> None:
    ours = ("measured in session 5", "branch `batch3`", "on the seed's table", "issue 10")
    kept = ("the v_d* < 0 branch has", "the same seed", "the seed 0 row", "a zenoh session")
    assert [bool(_NOT_OURS.search(s)) for s in ours] == [True] * 4
    assert [bool(_NOT_OURS.search(s)) for s in kept] == [False] * 4


def shown_commands(page: Path) -> list[str]:
    """Each `lejon ...` command of a page's shell blocks that has no placeholder in it."""
    blocks = re.findall(r"^```sh\n(.*?)^```", page.read_text(encoding="utf-8"), re.M | re.S)
    commands = []
    for block in blocks:
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("#")[0].split(";"):
                part = re.split(r"\s[0-9]?>", part)[0].strip().removesuffix("&").strip()
                words = part.split()
                placeholder = re.search(r"[A-Z]{2,}|\.\.\.|[|\[]", part)
                if words and words[0] in (".venv/bin/lejon", "lejon") and not placeholder:
                    commands.append(part)
    return commands


@pytest.mark.parametrize("page", PAGES, ids=name)
def test_that_every_lejon_command_shown_parses(page: Path, capsys: pytest.CaptureFixture[str]) -> None:
    failed = []
    for command in shown_commands(page):
        try:
            build_parser().parse_args(shlex.split(command)[1:])
        except SystemExit:
            failed.append(f"{command}: {capsys.readouterr().err.strip().splitlines()[-1:]}")
    assert failed == []


def test_that_the_readme_tour_is_checked() -> None:
    assert len(shown_commands(README)) >= 10, "the README's commands are no longer found in its shell blocks"


def struct_fields(struct: type[msgspec.Struct]) -> set[str]:
    out = set(struct.__struct_fields__)
    for field in msgspec.structs.fields(struct):
        if isinstance(field.type, type) and issubclass(field.type, msgspec.Struct):
            out.discard(field.name)
            out |= struct_fields(field.type)
    return out


def test_that_the_profile_reference_names_every_field() -> None:
    page = (ROOT / "docs" / "reference" / "profile.md").read_text(encoding="utf-8")
    assert sorted(f for f in struct_fields(DriveParameters) if f"`{f}`" not in page) == []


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
