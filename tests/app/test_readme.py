"""The README stays true: its config reference is the schema's, and the commands it lists exist."""

from __future__ import annotations

import re
from pathlib import Path

from autoski.cli import build_parser, reference_table

README = Path(__file__).resolve().parents[2] / "README.md"


def test_config_reference_in_readme_is_the_schema() -> None:
    assert reference_table() in README.read_text(encoding="utf-8")


def test_every_listed_command_parses() -> None:
    text = README.read_text(encoding="utf-8")
    parser = build_parser()
    commands = set(re.findall(r"^\s+autoski ([a-z]+(?: [a-z]+)?)", text, flags=re.MULTILINE))
    assert {"run", "paper", "course generate", "frames record", "perceive", "config show"} <= commands
    subs = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    for cmd in commands:
        head, *rest = cmd.split()
        assert head in subs, cmd
        if rest and rest[0] not in ("--open-loop",):
            inner = subs[head]._subparsers
            if inner is not None:
                assert rest[0] in inner._group_actions[0].choices, cmd
