"""Reading YAML configuration with errors that name the file, the key and the problem.

Every configuration file (scene, robot, URDF) is read by ``read_text``: a missing file, a
directory, an unreadable, empty, oversized or non-UTF-8 file is a ``ConfigError`` of one
line that names the file. A ``Section`` wraps one mapping of a file; each accessor checks
a value's type and range, and ``done()`` rejects the keys nobody asked for (an unknown key
is usually a typo).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

MAX_FILE_BYTES = 16 * 1024 * 1024  # the committed scenes are 5-17 kB; a generated lattice
# of 100 supports about 60 kB: a file this large is a mistake (a log, a mesh), not a scene


class ConfigError(ValueError):
    """A configuration file is unusable; the message names the file, the key and the problem."""


def read_text(path: Path, what: str = "file", max_bytes: int | None = None) -> str:
    """The text of a configuration file (``what`` names it in messages: "scene file"...),
    or a one-line ConfigError naming the file: missing, a directory, unreadable, empty,
    larger than ``max_bytes`` (default ``MAX_FILE_BYTES``), or not UTF-8."""
    path = Path(path)
    max_bytes = MAX_FILE_BYTES if max_bytes is None else max_bytes
    try:
        if path.is_dir():
            raise ConfigError(f"{path}: cannot read the {what}: it is a directory")
        if not path.exists():
            raise ConfigError(f"{path}: cannot read the {what}: no such file")
        if not path.is_file():  # a pipe or a device: reading it could block or never end
            raise ConfigError(f"{path}: cannot read the {what}: it is not a regular file")
        size = path.stat().st_size
        if size > max_bytes:
            raise ConfigError(f"{path}: is {size / 1e6:.1f} MB; a {what} is at most "
                              f"{max_bytes / 1e6:.1f} MB")
        with path.open("rb") as stream:
            data = stream.read(max_bytes + 1)  # the file may grow after stat
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the {what}: "
                          f"{error.strerror or error}") from error
    if len(data) > max_bytes:
        raise ConfigError(f"{path}: is larger than {max_bytes / 1e6:.1f} MB; a {what} is "
                          "not that large")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise ConfigError(f"{path}: is not UTF-8 text (byte 0x{data[error.start]:02x} at "
                          f"line {line}); save the {what} as UTF-8") from error
    if not text.strip():
        raise ConfigError(f"{path}: the {what} is empty")
    return text


class Section:
    def __init__(self, data: Any, file: Path, key: str = "") -> None:
        self.file, self.key = file, key
        if not isinstance(data, dict):
            self.fail(f"must be a mapping of keys to values, not {_kind(data)}")
        _check_keys(self, data)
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

    def strings(self, key: str) -> list[str]:
        """A non-empty list of distinct non-empty strings (names)."""
        value = self._get(key, None, True)
        if (not isinstance(value, list) or not value
                or any(not isinstance(v, str) or not v for v in value)):
            self.fail(f"must be a non-empty list of names, not {value!r}", key)
        repeated = sorted({v for v in value if value.count(v) > 1})
        if repeated:
            self.fail(f"names {repeated[0]!r} twice", key)
        return list(value)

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
        _check_keys(self, value, key)
        return value

    def path(self, key: str) -> Path:
        """A file path, relative to the directory of this file; it must exist."""
        value = Path(self.string(key))
        resolved = value if value.is_absolute() else (self.file.parent / value).resolve()
        if resolved.is_dir():
            self.fail(f"{resolved} is a directory, not a file", key)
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


def _kind(data: Any) -> str:
    if data is None:
        return "nothing (null)"
    return {list: "a list", str: "a string", bool: "a boolean", int: "a number",
            float: "a number"}.get(type(data), type(data).__name__)


def _check_keys(section: Section, data: dict, key: str | None = None) -> None:
    # YAML allows numbers, booleans and null as keys; every key here is a name.
    for name in data:
        if not isinstance(name, str):
            section.fail(f"key {name!r} must be a string (quote it)", key)


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, except that a key given twice in one mapping is an error (the
    plain loader keeps the last value silently)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # "<<: *defaults": merged keys may be overridden, by design
            key = self.construct_object(key_node, deep=True)
            try:
                repeated = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key: the constructor below says so
                continue
            if repeated:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} appears twice in one mapping", key_node.start_mark)
        return super().construct_mapping(node, deep)


def load_yaml(path: Path, what: str = "file") -> Section:
    """The top-level mapping of a YAML file (``what`` names it in messages)."""
    path = Path(path)
    text = read_text(path, what)
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML: {yaml_problem(error)}") from error
    except RecursionError as error:
        raise ConfigError(f"{path}: not valid YAML: nested too deeply") from error
    return Section(data, path)


def yaml_problem(error: yaml.YAMLError) -> str:
    """PyYAML's message (several lines, with a snippet) as one line: the problem, where."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or (str(error).splitlines()
                                                  or [type(error).__name__])[0]
    context = getattr(error, "context", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"{problem}{where}" + (f" ({context})" if context else "")


def unique_ids(items, what: str, where: Section, key: str) -> None:
    seen = set()
    for item in items:
        if item.id in seen:
            where.fail(f"duplicate {what} id {item.id!r}", key)
        seen.add(item.id)
