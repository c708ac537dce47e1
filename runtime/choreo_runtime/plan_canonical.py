"""Canonical serialisation of a plan and its digest.

The same content always gives the same bytes, on every machine and Python version we support:
object keys sorted by code point, no whitespace (separators ``,`` and ``:``), UTF-8 without
escaping, a trailing newline, and every float rounded to `FLOAT_DECIMALS` decimals and written
as Python's shortest round-trip repr of the rounded value (``-0.0`` becomes ``0.0``). Integers
stay integers and floats stay floats (``1`` and ``1.0`` are different content). NaN and
infinities are refused: JSON has no place for them and a robot must never drive towards one.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
from typing import Any, Mapping

import numpy as np

from .plan_types import PlanError

FLOAT_DECIMALS = 9
"""Floats are rounded to 1e-9 (a nanometre, a nanosecond, a nanoradian) before writing."""

DIGEST_PREFIX = "sha256:"


def child_path(path: str, key: Any) -> str:
    """The JSON path of `key` (a str key or an int index) inside the value at `path`."""
    if isinstance(key, int):
        return "{}[{}]".format(path, key)
    return key if not path else "{}.{}".format(path, key)


def normalise(value: Any, path: str = "") -> Any:
    """A fresh copy of `value` made of plain JSON types, floats rounded as they are written.

    Accepts mappings with str keys, lists, tuples and numpy arrays (as lists), str, bool, None,
    and int/float including numpy scalars. Raises PlanError naming the path of anything else.
    """
    return _normalise(value, path)


def _render(where: Any) -> str:
    """The JSON path of a (parent, key) chain built lazily while walking a document."""
    keys = []
    while isinstance(where, tuple):
        where, key = where
        keys.append(key)
    path = where
    for key in reversed(keys):
        path = child_path(path, key)
    return path


def _normalise(value: Any, where: Any) -> Any:
    # Exact type checks first: plans are hundreds of thousands of plain floats, and the
    # abstract-base-class checks below cost more than the rounding.
    kind = type(value)
    if kind is float:
        if math.isfinite(value):
            # + 0.0 turns -0.0 into 0.0 so that the sign of a rounded zero never changes bytes.
            return round(value, FLOAT_DECIMALS) + 0.0
        raise PlanError(
            "{} is not allowed in a plan (numbers must be finite)".format(value), _render(where)
        )
    if kind is str or kind is int or kind is bool or value is None:
        return value
    if kind is list or kind is tuple:
        return [_normalise(item, (where, i)) for i, item in enumerate(value)]
    if kind is dict or isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if type(key) is not str:
                raise PlanError("object keys must be strings, got {!r}".format(key), _render(where))
            out[key] = _normalise(item, (where, key))
        return out
    if isinstance(value, np.ndarray):
        return _normalise(value.tolist(), where)
    if isinstance(value, (str, bool, np.bool_)):
        # str.__str__ keeps a str subclass's (a str Enum's) text, where str() would not.
        return bool(value) if isinstance(value, np.bool_) else str.__str__(value)
    if isinstance(value, (list, tuple)):
        return [_normalise(item, (where, i)) for i, item in enumerate(value)]
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return _normalise(float(value), where)
    raise PlanError("{} is not a JSON value".format(type(value).__name__), _render(where))


def dumps_normalised(document: Any) -> bytes:
    """Canonical bytes of a document that `normalise` already produced."""
    try:
        text = json.dumps(
            document, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
        )
        return text.encode("utf-8") + b"\n"
    except UnicodeEncodeError as exc:
        raise PlanError("text that is not valid Unicode: {}".format(exc)) from None


def digest_normalised(document: Mapping[str, Any]) -> str:
    """The digest of a document that `normalise` already produced."""
    content = {key: value for key, value in document.items() if key != "digest"}
    return DIGEST_PREFIX + hashlib.sha256(dumps_normalised(content)).hexdigest()


def canonical_bytes(plan: Mapping[str, Any]) -> bytes:
    """The canonical bytes of `plan` (a mapping): what the compiler writes to the plan file."""
    return dumps_normalised(normalise(plan))


def plan_digest(plan: Mapping[str, Any]) -> str:
    """``"sha256:" + hex`` of the canonical bytes of `plan` without its `digest` key."""
    return digest_normalised(normalise(plan))
