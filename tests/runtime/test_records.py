"""`records.record`: the same frozen dataclass as `@dataclass(frozen=True)`, quicker to make."""

from __future__ import annotations

import dataclasses
import pickle

import pytest
from choreo_runtime.records import record


@record
class Sample:
    name: str
    value: float
    note: str | None = None
    tags: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Plain:
    name: str
    value: float
    note: str | None = None
    tags: tuple[str, ...] = ()


def test_a_record_behaves_as_the_frozen_dataclass():
    a, p = Sample("x", 1.5, tags=("t",)), Plain("x", 1.5, tags=("t",))
    assert dataclasses.astuple(a) == dataclasses.astuple(p)
    assert repr(a) == repr(p).replace("Plain", "Sample")
    assert a == Sample("x", 1.5, None, ("t",)) and a != Sample("x", 2.0, tags=("t",))
    assert hash(a) == hash(Sample("x", 1.5, tags=("t",)))
    assert dataclasses.replace(a, value=2.0) == Sample("x", 2.0, tags=("t",))
    assert pickle.loads(pickle.dumps(a)) == a
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.value = 3.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        Sample("x")  # type: ignore[call-arg]  # a field without default is required
    with pytest.raises(TypeError):
        Sample("x", 1.0, nope=1)  # type: ignore[call-arg]


def test_fields_that_are_not_plain_are_refused_when_the_class_is_made():
    with pytest.raises(TypeError, match="not plain"):

        @record
        class WithFactory:
            items: list = dataclasses.field(default_factory=list)  # type: ignore[type-arg]

    with pytest.raises(TypeError, match="__post_init__"):

        @record
        class WithPostInit:
            value: float

            def __post_init__(self) -> None:
                pass
