"""`record`: a frozen dataclass that is quick to make.

A robot makes several small immutable values every control step and for every message
(commands, states, step records, sync messages). A frozen dataclass sets each field in its
generated ``__init__`` through ``object.__setattr__`` (its own ``__setattr__`` refuses), which
costs several times what storing the fields does: a twelve-field record took about 3.5 µs to
make against 1 µs stored directly. `record` makes the same frozen dataclass (fields,
defaults, equality, hashing, ``repr``, ``dataclasses.replace``, the refusal to be changed)
with an ``__init__`` that stores the fields straight into the instance's ``__dict__``.

The price: an instance with a ``__dict__`` of its own is slower to read (CPython keeps the
attributes of an ordinary instance inline, faster to get at, until its ``__dict__`` is asked
for): about twice as long per attribute. So `record` is for values made often and read a few
times (a step's record and output, a follower's reference, the echoes and clock estimates of
the start synchronisation); a value that many read many times — a state broadcast read by
every teammate, a velocity command — stays a plain frozen dataclass.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any, Dict, List, Type, TypeVar

_T = TypeVar("_T")


def record(cls: Type[_T]) -> Type[_T]:
    """``@dataclass(frozen=True)`` with a quicker ``__init__`` of the same signature.

    For plain fields with or without a plain default (no ``default_factory``, no
    ``init=False``, no ``InitVar``, no ``__post_init__``): anything else raises TypeError
    here, at import, rather than behaving differently from the dataclass."""
    made = dataclasses.dataclass(frozen=True)(cls)
    generated = inspect.signature(made.__init__)  # type: ignore[misc]
    namespace: Dict[str, Any] = {}
    params: List[str] = []
    stores: List[str] = []
    for f in dataclasses.fields(made):
        if f.default_factory is not dataclasses.MISSING or not f.init:  # type: ignore[misc]
            raise TypeError("record {}: field {} is not plain".format(cls.__name__, f.name))
        if f.default is dataclasses.MISSING:
            params.append(f.name)
        else:
            namespace["_default_" + f.name] = f.default
            params.append("{0}=_default_{0}".format(f.name))
        stores.append("    d[{0!r}] = {0}\n".format(f.name))
    if hasattr(made, "__post_init__"):
        raise TypeError("record {}: __post_init__ is not supported".format(cls.__name__))
    source = "def __init__(self, {}):\n    d = self.__dict__\n{}".format(
        ", ".join(params), "".join(stores)
    )
    exec(source, namespace)  # what dataclasses itself does to make an __init__
    init = namespace["__init__"]
    init.__qualname__ = "{}.__init__".format(made.__qualname__)
    if inspect.signature(init).parameters.keys() != generated.parameters.keys():
        raise TypeError("record {}: fields that are not plain".format(cls.__name__))
    made.__init__ = init  # type: ignore[misc]
    return made
