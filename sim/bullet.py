"""pybullet, imported once without its "pybullet build time" banner on stderr (the banner would precede every
one-line error a command prints). Every simulator module takes ``pb`` from here."""

from __future__ import annotations

import os
import sys
from types import ModuleType


def _import_quietly() -> ModuleType:
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet

        module: ModuleType = pybullet
        return module
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


pb = _import_quietly()
