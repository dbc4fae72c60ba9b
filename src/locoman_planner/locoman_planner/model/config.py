"""Reading YAML configuration with errors that name the file, the key and the problem.

A ``Section`` wraps one mapping of a file; each accessor checks a value's type and range,
and ``done()`` rejects the keys nobody asked for (an unknown key is usually a typo).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration file is unusable; the message names the file, the key and the problem."""


class Section:
    def __init__(self, data: Any, file: Path, key: str = "") -> None:
        self.file, self.key = file, key
        if not isinstance(data, dict):
            self.fail(f"must be a mapping, not {type(data).__name__}")
        self.data = data
        self._used: set[str] = set()

    def where(self, key: str | None = None) -> str:
        path = self.key if key is None else (f"{self.key}.{key}" if self.key else key)
        return f"{self.file}: {path or '(top level)'}"

    def fail(self, problem: str, key: str | None = None):
        raise ConfigError(f"{self.where(key)}: {problem}")

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key: str, default: Any, required: bool) -> Any:
        self._used.add(key)
        if key not in self.data:
            if required:
                self.fail("is required but missing", key)
            return default
        return self.data[key]

    def string(self, key: str, default: str | None = None) -> str:
        value = self._get(key, default, default is None)
        if not isinstance(value, str) or not value:
            self.fail(f"must be a non-empty string, not {value!r}", key)
        return value

    def number(self, key: str, default: float | None = None, low: float = -math.inf,
               high: float = math.inf, strict_low: bool = False) -> float:
        value = self._get(key, default, default is None)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(f"must be a finite number, not {value!r}", key)
        if value < low or value > high or (strict_low and value <= low):
            bound = f"> {low:g}" if strict_low else f">= {low:g}"
            self.fail(f"must be {bound} and <= {high:g}, not {value!r}", key)
        return float(value)

    def integer(self, key: str, choices: tuple[int, ...], default: int | None = None) -> int:
        value = self._get(key, default, default is None)
        if isinstance(value, bool) or not isinstance(value, int) or value not in choices:
            self.fail(f"must be one of {', '.join(map(str, choices))}, not {value!r}", key)
        return value

    def boolean(self, key: str, default: bool | None = None) -> bool:
        value = self._get(key, default, default is None)
        if not isinstance(value, bool):
            self.fail(f"must be true or false, not {value!r}", key)
        return value

    def vector(self, key: str, size: int, default: tuple | None = None) -> tuple[float, ...]:
        value = self._get(key, default, default is None)
        if (not isinstance(value, (list, tuple)) or len(value) != size
                or any(isinstance(v, bool) or not isinstance(v, (int, float))
                       or not math.isfinite(v) for v in value)):
            self.fail(f"must be a list of {size} finite numbers, not {value!r}", key)
        return tuple(float(v) for v in value)

    def section(self, key: str, required: bool = True) -> Section | None:
        value = self._get(key, None, required)
        if value is None:
            return None
        return Section(value, self.file, self._child(key))

    def sections(self, key: str, required: bool = True) -> list[Section]:
        value = self._get(key, [], required)
        if not isinstance(value, list):
            self.fail(f"must be a list, not {type(value).__name__}", key)
        return [Section(item, self.file, f"{self._child(key)}[{i}]") for i, item in enumerate(value)]

    def mapping(self, key: str, required: bool = True) -> dict[str, Any]:
        value = self._get(key, {}, required)
        if not isinstance(value, dict):
            self.fail(f"must be a mapping, not {type(value).__name__}", key)
        return value

    def path(self, key: str) -> Path:
        """A file path, relative to the directory of this file; it must exist."""
        value = Path(self.string(key))
        resolved = value if value.is_absolute() else (self.file.parent / value).resolve()
        if not resolved.is_file():
            self.fail(f"file {resolved} does not exist", key)
        return resolved

    def _child(self, key: str) -> str:
        return f"{self.key}.{key}" if self.key else key

    def done(self) -> None:
        unknown = sorted(set(self.data) - self._used)
        if unknown:
            self.fail(f"unknown key {unknown[0]!r} (known here: {', '.join(sorted(self._used))})",
                      unknown[0])


def load_yaml(path: Path) -> Section:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as error:
        raise ConfigError(f"{path}: cannot read: {error.strerror}") from error
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML: {error}") from error
    return Section(data, path)


def unique_ids(items, what: str, where: Section, key: str) -> None:
    seen = set()
    for item in items:
        if item.id in seen:
            where.fail(f"duplicate {what} id {item.id!r}", key)
        seen.add(item.id)
