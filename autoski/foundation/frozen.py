"""A faster ``__init__`` for the frozen records built every control tick (DESIGN.md section 2: messages are frozen).

A frozen dataclass's generated ``__init__`` sets each field with ``object.__setattr__`` (its own ``__setattr__``
refuses): a record of 36 fields then takes 5 us to build on a desktop CPU, more than the arithmetic that fills
it. ``quick_init`` gives such a class an ``__init__`` with the same signature (positional or keyword, the same
defaults) that installs the instance's ``__dict__`` in one call. The class stays a frozen dataclass: assigning a
field still raises ``FrozenInstanceError``; ``fields``, ``replace``, ``asdict``, equality, hashing and ``repr``
are the dataclass's own.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

T = TypeVar("T")


def quick_init(cls: type[T]) -> type[T]:
    """Replace the ``__init__`` of the frozen, non-slotted dataclass ``cls`` (decorate above ``@dataclass``).

    Refuses what the one-call form cannot do: a ``__post_init__``, ``default_factory``, ``init=False`` or
    keyword-only fields, ``__slots__``."""
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen:
        raise TypeError(f"quick_init: {cls.__name__} is not a frozen dataclass")
    if "__slots__" in cls.__dict__ or hasattr(cls, "__post_init__"):
        raise TypeError(f"quick_init: {cls.__name__} has __slots__ or __post_init__")
    names: list[str] = []
    defaults: dict[str, object] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if not f.init or f.kw_only or f.default_factory is not dataclasses.MISSING:
            raise TypeError(f"quick_init: {cls.__name__}.{f.name} is init=False, keyword-only or has a factory")
        names.append(f.name)
        if f.default is not dataclasses.MISSING:
            defaults[f"_default_{f.name}"] = f.default
    args = ", ".join(n if f"_default_{n}" not in defaults else f"{n}=_default_{n}" for n in names)
    items = ", ".join(f"{n!r}: {n}" for n in names)
    source = f"def __init__(self, {args}):\n    _set(self, '__dict__', {{{items}}})\n"
    namespace: dict[str, object] = {"_set": object.__setattr__, **defaults}
    exec(source, namespace)
    init: Any = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    init.__annotations__ = dict(cls.__init__.__annotations__)  # the signature reads as the dataclass's
    cls.__init__ = init  # type: ignore[method-assign]
    return cls
