"""The README and docs/ stay true: the config page is the schema's, the commands listed exist, the links
resolve, and no page speaks of a session or an issue number."""

from __future__ import annotations

import re
from pathlib import Path

from autoski.cli import build_parser, config_page

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]


def test_config_page_is_the_schema() -> None:
    assert (ROOT / "docs" / "config.md").read_text(encoding="utf-8") == config_page()


def test_every_listed_command_parses() -> None:
    parser = build_parser()
    subs = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    listed: set[str] = set()
    for page in PAGES:
        listed |= set(re.findall(r"^\s+autoski ([a-z]+(?: [a-z]+)?)", page.read_text(encoding="utf-8"),
                                 flags=re.MULTILINE))
    assert {"run", "paper", "course generate", "frames record", "perceive", "config show", "batch", "compare",
            "report"} <= listed
    for cmd in listed:
        head, *rest = cmd.split()
        assert head in subs, cmd
        if rest and rest[0] not in ("--open-loop",):
            inner = subs[head]._subparsers
            if inner is not None:
                assert rest[0] in inner._group_actions[0].choices, cmd


def test_links_resolve() -> None:
    for page in PAGES:
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), (page.name, target)


def test_readme_is_a_front_page() -> None:
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 200


def test_no_session_or_issue_wording() -> None:
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        assert not re.search(r"\bthis session\b|\bprevious session\b|\bsessions?'|(?<![\w&])#\d+\b", text, re.I), page
