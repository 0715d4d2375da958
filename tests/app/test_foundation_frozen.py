"""``quick_init``: the one-call ``__init__`` of the per-tick frozen records behaves as the dataclass's own."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

from autoski.foundation.frozen import quick_init
from control.messages import ControllerOutput
from sim.messages import Observation, OdometryPose, Truth


@dataclasses.dataclass(frozen=True)
class _Plain:
    a: float
    b: int = 3
    c: str = "c"


@quick_init
@dataclasses.dataclass(frozen=True)
class _Quick:
    a: float
    b: int = 3
    c: str = "c"


def test_same_signature_defaults_and_errors_as_the_dataclass() -> None:
    assert str(inspect.signature(_Quick)) == str(inspect.signature(_Plain))
    for args, kwargs in (((1.5,), {}), ((1.5, 4), {}), ((1.5,), {"c": "x"}), ((), {"a": 2.0, "b": 5, "c": "y"})):
        assert dataclasses.asdict(_Quick(*args, **kwargs)) == dataclasses.asdict(_Plain(*args, **kwargs))
    for args, kwargs in (((), {}), ((1.0, 2, "c", 4), {}), ((1.0,), {"d": 1}), ((1.0,), {"a": 2.0})):
        with pytest.raises(TypeError):
            _Plain(*args, **kwargs)
        with pytest.raises(TypeError):
            _Quick(*args, **kwargs)


def test_still_a_frozen_dataclass() -> None:
    q = _Quick(1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        q.a = 2.0  # type: ignore[misc]
    assert q == _Quick(1.0) and q != _Quick(1.0, 4) and hash(q) == hash(_Quick(1.0))
    assert dataclasses.replace(q, b=7) == _Quick(1.0, 7)
    assert repr(q) == "_Quick(a=1.0, b=3, c='c')"


def test_refuses_what_one_call_cannot_do() -> None:
    with pytest.raises(TypeError, match="not a frozen dataclass"):
        quick_init(dataclasses.dataclass(type("Mutable", (), {"__annotations__": {"a": "float"}})))
    with pytest.raises(TypeError, match="__slots__"):
        slotted = dataclasses.dataclass(frozen=True, slots=True)(type("S", (), {"__annotations__": {"a": "float"}}))
        quick_init(slotted)
    with pytest.raises(TypeError, match="factory"):
        @quick_init
        @dataclasses.dataclass(frozen=True)
        class _Factory:
            a: list[int] = dataclasses.field(default_factory=list)


@pytest.mark.parametrize("cls", [Truth, Observation, OdometryPose, ControllerOutput])
def test_the_tick_records_build_every_field(cls: type) -> None:
    fields = dataclasses.fields(cls)
    values = {f.name: i + 0.5 for i, f in enumerate(fields)}
    record = cls(**values)
    assert {f.name: getattr(record, f.name) for f in fields} == values
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(record, fields[0].name, 0.0)
