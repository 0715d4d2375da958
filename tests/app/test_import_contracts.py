"""The import-linter contract "the layers import only the foundation" lists every application module: a new
module of autoski outside ``autoski.foundation`` must be added to its ``forbidden_modules`` (the contract has no
ignore rule, so a missing module would be an unchecked way up from a layer into the application)."""

from __future__ import annotations

import pkgutil
import tomllib
from pathlib import Path
from typing import Any

import autoski

ROOT = Path(__file__).resolve().parents[2]
LAYERS_CONTRACT = "the layers import only the foundation of autoski, never the application"
FOUNDATION = "autoski.foundation"


def _contracts() -> dict[str, dict[str, Any]]:
    with (ROOT / "pyproject.toml").open("rb") as fh:
        config = tomllib.load(fh)
    return {c["name"]: c for c in config["tool"]["importlinter"]["contracts"]}


def _autoski_modules() -> list[str]:
    return [m.name for m in pkgutil.walk_packages(autoski.__path__, "autoski.")]


def _in_foundation(name: str) -> bool:
    return name == FOUNDATION or name.startswith(FOUNDATION + ".")


def _covered(name: str, listed: set[str]) -> bool:
    """``name`` or a package above it (below the root ``autoski``) is listed: import-linter's forbidden
    contracts treat a listed package as the package and everything under it."""
    parts = name.split(".")
    return any(".".join(parts[:n]) in listed for n in range(2, len(parts) + 1))


def test_every_application_module_is_forbidden_to_the_layers() -> None:
    contract = _contracts()[LAYERS_CONTRACT]
    assert contract["type"] == "forbidden"
    assert sorted(contract["source_modules"]) == ["control", "perception", "planning", "sim"]
    assert "ignore_imports" not in contract
    listed = set(contract["forbidden_modules"])
    modules = _autoski_modules()
    missing = [m for m in modules if not _in_foundation(m) and not _covered(m, listed)]
    assert not missing, f"add to forbidden_modules of {LAYERS_CONTRACT!r}: {missing}"


def test_the_list_names_only_application_modules_that_exist() -> None:
    listed = _contracts()[LAYERS_CONTRACT]["forbidden_modules"]
    modules = set(_autoski_modules())
    assert not [m for m in listed if m not in modules], "forbidden_modules names a module that does not exist"
    assert not [m for m in listed if _in_foundation(m)], "the foundation must stay importable by the layers"
    assert len(listed) == len(set(listed))


def test_the_foundation_imports_no_layer() -> None:
    contract = _contracts()["the foundation imports no layer"]
    assert contract["source_modules"] == [FOUNDATION]
    assert {"sim", "perception", "planning", "control", "pybullet"} <= set(contract["forbidden_modules"])
    assert not any("ignore_imports" in c for c in _contracts().values())
