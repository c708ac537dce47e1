"""Fleet files: the figures of the robots actually in the show, overriding the catalogue.

A fleet file is TOML with one table per model under `models`. A catalogue model's table
overrides some of its figures; any other name adds a model, which needs at least its
footprint and top speed:

    [models.husky]              # our HUSKY's firmware limits it
    v_max_m_s = 0.8

    [models.jackal]             # a model the catalogue does not have
    length_m = 0.51
    width_m = 0.43
    v_max_m_s = 2.0             # w_max_rad_s, a_max_m_s2, alpha_max_rad_s2 are optional

Every figure is a positive, finite number in the unit its key names, from `MINIMA` to
`LIMITS`.
Mistakes are diagnostics on the fleet file (C250–C253); the entries without mistakes still
apply.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from choreolang import codes
from choreolang import language as lang
from choreolang.diagnostics import Diagnostic
from choreolang.models import CATALOGUE, RobotModel
from choreolang.source import SourceFile, Span

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

FIELDS = ("length_m", "width_m", "v_max_m_s", "w_max_rad_s", "a_max_m_s2", "alpha_max_rad_s2")
REQUIRED_FOR_NEW = ("length_m", "width_m", "v_max_m_s")
LIMITS = {
    "length_m": (10.0, "m"),
    "width_m": (10.0, "m"),
    "v_max_m_s": (10.0, "m/s"),
    "w_max_rad_s": (4 * math.pi, "rad/s"),
    "a_max_m_s2": (20.0, "m/s²"),
    "alpha_max_rad_s2": (100.0, "rad/s²"),
}
"""The largest value of each figure: a robot of a show on a floor, not a car or a drone (and
the verifier's work grows with how fast the robots move and turn)."""
MINIMA = {
    "length_m": 0.05,
    "width_m": 0.05,
    "v_max_m_s": 0.05,
    "w_max_rad_s": 0.1,
    "a_max_m_s2": 0.05,
    "alpha_max_rad_s2": 0.1,
}
"""The smallest value of each figure (units as `LIMITS`): a robot, not a typo — a plan keeps
nine decimals, so a 1e-300 m robot became one of length 0 (an internal error)."""
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")
_POSITION = re.compile(r"\s*\(at line (\d+), column (\d+)\)$")
_AT_END = re.compile(r"\s*\(at end of document\)$")


@dataclass(frozen=True)
class Fleet:
    """The model catalogue with a fleet file applied, and the file's diagnostics."""

    source: SourceFile
    models: Mapping[str, RobotModel]
    diagnostics: tuple[Diagnostic, ...]

    @property
    def has_errors(self) -> bool:
        """True when any entry of the file was refused."""
        return any(d.is_error for d in self.diagnostics)


def load_fleet(source: SourceFile, catalogue: Mapping[str, RobotModel] = CATALOGUE) -> Fleet:
    """`catalogue` with the fleet file `source` applied; never raises for a bad file."""
    try:
        data = tomllib.loads(source.text)
    except tomllib.TOMLDecodeError as error:
        return Fleet(source, dict(catalogue), (_syntax_error(source, error),))
    return _Loader(source, catalogue).run(data)


def _syntax_error(source: SourceFile, error: tomllib.TOMLDecodeError) -> Diagnostic:
    message = str(error)
    offset = 0
    m = _POSITION.search(message)
    if m is not None:
        line, column = int(m.group(1)), int(m.group(2))
        message = message[: m.start()]
        if 1 <= line <= max(source.line_count, 1) and source.text:
            line_span = source.line_span(min(line, source.line_count))
            offset = min(line_span.start + column - 1, line_span.end)
    elif (end := _AT_END.search(message)) is not None:
        message, offset = message[: end.start()], len(source.text)
    return codes.FLEET_SYNTAX.at(
        Span(offset, min(offset + 1, len(source.text))),
        f"the fleet file is not valid TOML: {message[:1].lower()}{message[1:]}",
        label="here",
        hint="write `key = value` lines under `[models.NAME]` headers, e.g. `v_max_m_s = 0.8`",
    )


class _Loader:
    def __init__(self, source: SourceFile, catalogue: Mapping[str, RobotModel]) -> None:
        self.source = source
        self.models = dict(catalogue)
        self.diagnostics: list[Diagnostic] = []

    def run(self, data: dict[str, Any]) -> Fleet:
        for key in data:
            if key != "models":
                self._error(
                    codes.FLEET_UNKNOWN_KEY,
                    self._find(key),
                    f"unknown table `{key}` in the fleet file",
                    "the fleet file has one table, `[models.NAME]` for each model",
                )
        models = data.get("models", {})
        if not isinstance(models, dict):
            self._error(
                codes.FLEET_BAD_VALUE,
                self._find("models"),
                "`models` must be a table of models",
                "write one `[models.NAME]` table per model",
            )
            models = {}
        for name, entry in models.items():
            self._model(name, entry)
        return Fleet(self.source, self.models, tuple(self.diagnostics))

    def _model(self, name: str, entry: Any) -> None:
        if not _NAME.fullmatch(name) or name in lang.BY_WORD:
            self._error(
                codes.FLEET_UNKNOWN_KEY,
                self._find(name),
                f"`{name}` cannot name a model",
                "model names start with a letter or `_` and hold letters, digits, `_` and `-`; "
                "keywords are reserved",
            )
            return
        if not isinstance(entry, dict):
            self._error(
                codes.FLEET_BAD_VALUE,
                self._find(name),
                f"model `{name}` must be a table of figures",
                f"write `[models.{name}]` followed by `key = value` lines",
            )
            return
        figures: dict[str, float] = {}
        for key, value in entry.items():
            if key not in FIELDS:
                self._error(
                    codes.FLEET_UNKNOWN_KEY,
                    self._find(key, after=name),
                    f"model `{name}` has no figure `{key}`",
                    "the figures are " + ", ".join(f"`{f}`" for f in FIELDS),
                )
                continue
            number = _positive(value)
            if number is None:
                self._error(
                    codes.FLEET_BAD_VALUE,
                    self._find(key, after=name, value=True),
                    f"`{key}` of model `{name}` must be a positive number, found {value!r}",
                    f"write e.g. `{key} = {getattr(CATALOGUE['husky'], key)}`",
                )
                continue
            top, unit = LIMITS[key]
            if number > top:
                self._error(
                    codes.FLEET_BAD_VALUE,
                    self._find(key, after=name, value=True),
                    f"`{key}` of model `{name}` is {value!r}, more than the {top:.4g} {unit} a "
                    "show's robot may have",
                    f"write the robot's real figure, at most {top:.4g} {unit}",
                )
                continue
            if number < MINIMA[key]:
                self._error(
                    codes.FLEET_BAD_VALUE,
                    self._find(key, after=name, value=True),
                    f"`{key}` of model `{name}` is {value!r}, less than the {MINIMA[key]:.4g} "
                    f"{unit} a show's robot has at least",
                    f"write the robot's real figure, at least {MINIMA[key]:.4g} {unit}",
                )
                continue
            figures[key] = number
        base = self.models.get(name)
        if base is not None:
            values: dict[str, Any] = {**dataclasses.asdict(base), **figures}
            self.models[name] = RobotModel(**values)
            return
        missing = [f for f in REQUIRED_FOR_NEW if f not in figures]
        if missing:
            shown = ", ".join(f"`{f}`" for f in missing)
            self._error(
                codes.FLEET_MISSING_FIELD,
                self._find(name),
                f"the new model `{name}` lacks {shown}",
                f"a model the catalogue does not have needs {', '.join(REQUIRED_FOR_NEW)}",
            )
            return
        new: dict[str, Any] = {"name": name, **figures}
        self.models[name] = RobotModel(**new)

    def _error(self, code: Any, span: Span, message: str, hint: str) -> None:
        self.diagnostics.append(code.at(span, message, hint=hint))

    def _find(self, key: str, after: str | None = None, value: bool = False) -> Span:
        """Where `key` is written (after the header of model `after`), or the file start.

        TOML's parser keeps no positions, so this looks for the key as a word; with `value`,
        the span is the value after the key's `=`.
        """
        text = self.source.text
        start = 0
        if after is not None:
            header = re.search(
                rf"^[ \t]*\[[ \t]*models[ \t]*\.[ \t]*\"?{re.escape(after)}\b", text, re.M
            )
            anywhere = re.search(rf"\b{re.escape(after)}\b", text)
            found = header or anywhere
            start = found.end() if found is not None else 0
        m = re.compile(rf"(?<![\w-]){re.escape(key)}(?![\w-])").search(text, start)
        if m is None:
            return Span(0, 0)
        if value:
            v = re.compile(r"[ \t]*=[ \t]*([^#\n]*?)[ \t]*(?:#|$)", re.M).match(text, m.end())
            if v is not None and v.group(1):
                return Span(v.start(1), v.end(1))
        return Span(m.start(), m.end())


def _positive(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    number = float(value)
    return number if math.isfinite(number) and number > 0 else None
