"""Lint configuration: the `[tool.choreo.lint]` table of the nearest `pyproject.toml`, or the
`[lint]` table of the nearest `choreo.toml`, searched upwards from the scenario's folder.

    [tool.choreo.lint]          # in pyproject.toml; in choreo.toml the table is [lint]
    select = ["C", "L1", "L2"]  # report only warnings with these code prefixes (default: all)
    ignore = ["C235"]           # and not these

In each folder a `choreo.toml` counts before a `pyproject.toml`; a `pyproject.toml` without a
`[tool.choreo.lint]` table is passed over. The first file found wins (tables of files further
up are not merged in). Command-line `--select` replaces the file's `select`; `--ignore` adds
to its `ignore`.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from choreolang.lint import CodeSelectionError, Selection, code_prefixes

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

CHOREO_TOML = "choreo.toml"
PYPROJECT_TOML = "pyproject.toml"
KEYS = ("select", "ignore")


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class LintConfig:
    """The lint settings of one configuration file (or the defaults, with `path` None)."""

    select: tuple[str, ...] = ()
    ignore: tuple[str, ...] = ()
    path: Path | None = None

    def selection(
        self, select: Sequence[str] | None = None, ignore: Sequence[str] = ()
    ) -> Selection:
        """The selection with command-line `select` (replacing) and `ignore` (adding)."""
        return Selection(
            tuple(select) if select is not None else self.select, self.ignore + tuple(ignore)
        )


def find_config(start: Path) -> tuple[Path, dict[str, Any]] | None:
    """The nearest configuration file at or above `start` and its lint table, or None."""
    folder = start.resolve()
    if not folder.is_dir():
        folder = folder.parent
    for candidate in (folder, *folder.parents):
        choreo = candidate / CHOREO_TOML
        if choreo.is_file():
            table = _table(choreo, ("lint",))
            return choreo, table if table is not None else {}
        pyproject = candidate / PYPROJECT_TOML
        if pyproject.is_file():
            table = _table(pyproject, ("tool", "choreo", "lint"))
            if table is not None:
                return pyproject, table
    return None


def load_config(start: Path) -> LintConfig:
    """The lint configuration that applies to scenarios in the folder `start`.

    Raises ConfigError for a file that is not TOML, has unknown keys or names unknown codes.
    """
    found = find_config(start)
    if found is None:
        return LintConfig()
    path, table = found
    unknown = sorted(set(table) - set(KEYS))
    if unknown:
        raise ConfigError(f"{path}: unknown lint setting `{unknown[0]}` (known: {', '.join(KEYS)})")
    values: dict[str, tuple[str, ...]] = {}
    for key in KEYS:
        items = table.get(key, [])
        if not isinstance(items, list) or not all(isinstance(i, str) for i in items):
            raise ConfigError(f'{path}: `{key}` must be a list of code strings, e.g. ["L1"]')
        try:
            values[key] = code_prefixes(items)
        except CodeSelectionError as error:
            raise ConfigError(f"{path}: `{key}`: {error}") from None
    return LintConfig(values["select"], values["ignore"], path)


def _table(path: Path, keys: tuple[str, ...]) -> dict[str, Any] | None:
    try:
        with path.open("rb") as f:
            data: Any = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: {error}") from None
    for key in keys:
        if not isinstance(data, dict) or key not in data:
            return None
        data = data[key]
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: `[{'.'.join(keys)}]` must be a table")
    return data
