"""The courses shipped with the package (``default``: the quick start's slalom; ``paper``: the paper's test course).

They belong to the installed package, so a command finds them from any folder: ``--course paper`` (or the
repository path ``courses/paper.yaml`` run from elsewhere) names the shipped file.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent


def shipped_courses() -> dict[str, Path]:
    """Name -> file of every shipped course."""
    return {p.stem: p for p in sorted(HERE.glob("*.yaml"))}


def course_path(text: str) -> Path:
    """The course file a ``--course`` value names: the file at that path if there is one, else the shipped course
    of that name (``paper``, ``paper.yaml`` or ``courses/paper.yaml``); otherwise the path as given (the reader
    then says it is not found)."""
    path = Path(text)
    if path.exists():
        return path
    shipped = shipped_courses()
    stem = path.name[:-5] if path.name.endswith(".yaml") else path.name
    if stem in shipped and (len(path.parts) == 1 or path.parent == Path("courses")):
        return shipped[stem]
    return path
