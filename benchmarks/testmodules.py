"""Helper modules of the test suite that the benchmarks reuse (the perception tests' synthetic renderer, the
planning tests' kinematic loop), loaded from ``tests/`` by path: the tests have no package of their own."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def load_test_module(relative_path: str, name: str) -> ModuleType:
    """The module at ``tests/<relative_path>``, registered as ``name``."""
    path = ROOT / "tests" / relative_path
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
