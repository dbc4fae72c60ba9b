"""The files `locoman` commands write (plans, graphs, world states, reports): checked before
the work, written whole or not at all."""

from __future__ import annotations

import json
import os
import tempfile

import yaml

OUTPUT_SUFFIXES = (".yaml", ".yml", ".json")


def check_output(path: str, flag: str = "--output",
                 suffixes: tuple[str, ...] = OUTPUT_SUFFIXES) -> str:
    """Why a file could not be written to ``path``, or "" if it can: checked before the
    work, so that a plan is not lost after it."""
    if not path.endswith(suffixes):
        names = ", ".join(suffixes[:-1]) + f" or {suffixes[-1]}" if len(suffixes) > 1 \
            else suffixes[0]
        return f"{flag} {path}: the file name must end in {names}"
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        return f"{flag} {path}: no directory {directory}"
    if os.path.isdir(path):
        return f"{flag} {path} is a directory"
    # Try it rather than ask os.access: root passes every access check, yet cannot
    # create files in /proc or on a read-only mount.
    try:
        if os.path.exists(path):
            with open(path, "r+b"):
                pass
        else:
            with open(path, "xb"):
                pass
            os.unlink(path)
    except OSError as error:
        return f"{flag} {path}: cannot write there ({error.strerror or error})"
    return ""


def save_plan(data, path: str) -> tuple[str, str]:
    """Write the plan to ``path``, or if that fails after all, to a file in the temporary
    directory. Returns (the path written or "", why ``path`` failed or "")."""
    try:
        write_plan(data, path)
        return path, ""
    except OSError as error:
        why = f"cannot write {path}: {error.strerror or error}"
    descriptor, fallback = tempfile.mkstemp(prefix="locoman_plan_",
                                            suffix=os.path.splitext(path)[1] or ".yaml")
    os.close(descriptor)
    try:
        write_plan(data, fallback)
    except OSError:
        return "", why
    return fallback, why


def write_plan(data, path: str) -> None:
    """Write plain data as JSON or YAML (libyaml's C emitter when present: the pure-Python
    one takes several times as long on a 3,000-point plan). The file appears whole or not
    at all: it is written beside ``path`` and renamed, so that a full disk leaves no
    truncated plan for a controller to read."""
    directory = os.path.dirname(os.path.abspath(path))
    descriptor, partial = tempfile.mkstemp(prefix=".locoman_plan_", dir=directory)
    try:
        with os.fdopen(descriptor, "w") as f:
            if path.endswith(".json"):
                json.dump(data, f)
            else:
                yaml.dump(data, f, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                          sort_keys=False)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(partial, 0o666 & ~umask)  # as open() would have made it, not mkstemp's 0600
        os.replace(partial, path)
    except BaseException:
        if os.path.exists(partial):
            os.unlink(partial)
        raise
