"""The one place that reads files a user hands to frankctl, and the limits on them.

Configs, ``robot:`` parameter files, ``--params``, sweep files, and the JSON/CSV files of run and
sweep directories (metadata.json, sweep.json, points.csv) are all read here. Whatever is wrong
with one (missing, a directory, unreadable, not UTF-8 text, too large, not valid YAML/JSON, an
alias bomb, a Python tag, not a mapping) becomes a :class:`UserFileError`: one line naming the
file and the rule, which the CLI prints before exiting with code 2 (docs/limits.md).

YAML is read with a :class:`yaml.SafeLoader` subclass that keeps ``safe_load`` semantics
(no Python tags, plain data only) and refuses documents whose aliases expand to more than
:data:`MAX_YAML_NODES` nodes, so a few hundred bytes cannot make a gigabyte of config.
"""
from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

import yaml



class ConfigError(Exception):
    """A config problem, already phrased for the user: one line per problem."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))

MAX_FILE_BYTES = 16 * 1024 * 1024   # configs, params, sweep files, metadata/sweep JSON
MAX_CSV_BYTES = 1024 * 1024 * 1024  # points.csv / logs (they grow with the run)
MAX_YAML_NODES = 100_000            # nodes after alias expansion
MAX_SHOWN_CHARS = 80                # values quoted in messages are cut to this


class UserFileError(ConfigError):
    """A user file that cannot be used; one line naming the file and the rule."""

    def __init__(self, path: str | Path, rule: str):
        self.path, self.rule = Path(path), rule
        super().__init__([f"{path}: {rule}"])


def shorten(value: Any, limit: int = MAX_SHOWN_CHARS) -> str:
    """repr of a value for a message, cut to ``limit`` characters."""
    text = repr(value).replace("\n", "\\n")
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --------------------------------------------------------------------------- raw text

def read_bytes(path: str | Path, *, what: str = "file", max_bytes: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file no larger than ``max_bytes``; UserFileError otherwise."""
    path = Path(path)
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise UserFileError(path, f"is a directory, expected a {what}")
        if not stat.S_ISREG(st.st_mode):  # a FIFO would block open() until a writer came
            raise UserFileError(path, f"is not a regular file (a FIFO, socket or device); a {what} must be a file")
        if st.st_size > max_bytes:
            raise UserFileError(path, f"is {st.st_size} bytes; a {what} may be at most {max_bytes} bytes")
        # O_NONBLOCK: a regular file swapped for a FIFO after the stat still cannot block the open
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise UserFileError(path, f"is not a regular file (a FIFO, socket or device); a {what} must be a file")
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise UserFileError(path, f"{what} not found{_similar_file(path)}") from None
    except NotADirectoryError:
        raise UserFileError(path, f"{what} not found (a parent is not a directory)") from None
    except PermissionError:
        raise UserFileError(path, f"{what} is not readable (permission denied)") from None
    except OSError as exc:
        raise UserFileError(path, f"{what} cannot be read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise UserFileError(path, f"a {what} may be at most {max_bytes} bytes")
    return data


def read_text(path: str | Path, *, what: str = "file", max_bytes: int = MAX_FILE_BYTES) -> str:
    """A UTF-8 text file (no NUL bytes); UserFileError for binary data."""
    data = read_bytes(path, what=what, max_bytes=max_bytes)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UserFileError(path, f"is not UTF-8 text (byte {exc.start}); a {what} must be text") from None
    if "\x00" in text:
        raise UserFileError(path, f"contains NUL bytes; a {what} must be text")
    return text


# --------------------------------------------------------------------------- YAML

class _BudgetExceeded(yaml.YAMLError):
    pass


class LimitedSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses alias expansion beyond :data:`MAX_YAML_NODES` nodes
    (and recursive aliases)."""

    max_nodes = MAX_YAML_NODES

    def compose_document(self):
        node = super().compose_document()
        _expanded_size(node, self.max_nodes)
        _check_duplicate_keys(node)
        return node


class _DuplicateKey(yaml.YAMLError):
    def __init__(self, key: str, line: int):
        self.key, self.line = key, line
        super().__init__(key)


_MERGE_TAG = "tag:yaml.org,2002:merge"


def _check_duplicate_keys(root: yaml.Node) -> None:
    """A key written twice in one mapping is an error (safe_load keeps the last one silently).
    Checked on the composed nodes, before ``<<`` merges are flattened: a key overriding a merged
    one is not a duplicate. The message names the dotted key."""
    seen: set[int] = set()

    def walk(node: yaml.Node, prefix: str) -> None:
        if id(node) in seen:  # an alias: checked where its anchor was
            return
        seen.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            for i, child in enumerate(node.value):
                walk(child, f"{prefix}.{i}" if prefix else str(i))
        elif isinstance(node, yaml.MappingNode):
            keys: set[tuple[str, str]] = set()
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode) and k.tag != _MERGE_TAG:
                    name = f"{prefix}.{k.value}" if prefix else str(k.value)
                    if (k.tag, k.value) in keys:
                        raise _DuplicateKey(name, k.start_mark.line + 1)
                    keys.add((k.tag, k.value))
                    walk(v, name)
                else:
                    walk(v, prefix)

    walk(root, "")


def _expanded_size(root: yaml.Node, budget: int) -> int:
    """Nodes in the document with every alias expanded, computed without expanding it."""
    sizes: dict[int, int] = {}
    on_path: set[int] = set()

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in on_path:
            raise _BudgetExceeded("recursive alias (a node that contains itself)")
        on_path.add(key)
        n = 1
        if isinstance(node, yaml.SequenceNode):
            for child in node.value:
                n += size(child)
                if n > budget:
                    break
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                n += size(k) + size(v)
                if n > budget:
                    break
        on_path.discard(key)
        if n > budget:
            raise _BudgetExceeded(f"expands to more than {budget} nodes (alias bomb?)")
        sizes[key] = n
        return n

    return size(root)


def parse_yaml(text: str, source: str | Path) -> Any:
    """``yaml.safe_load`` of ``text`` with the alias budget; UserFileError names ``source``."""
    try:
        return yaml.load(text, Loader=LimitedSafeLoader)  # noqa: S506 - a SafeLoader subclass
    except _DuplicateKey as exc:
        raise UserFileError(source, f"{shorten(exc.key, 60)}: duplicate key (line {exc.line}); "
                                    "a key may appear once in a mapping") from None
    except _BudgetExceeded as exc:
        raise UserFileError(source, f"YAML {exc}; at most {MAX_YAML_NODES} nodes after alias expansion") from None
    except yaml.constructor.ConstructorError as exc:
        where = f" (line {exc.problem_mark.line + 1})" if exc.problem_mark else ""
        raise UserFileError(source, f"YAML tag not allowed{where}: {shorten(exc.problem, 60)}; "
                                    "only plain data (safe_load)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise UserFileError(source, f"not valid YAML{where}: {problem}") from None
    except RecursionError:
        raise UserFileError(source, "YAML nested too deeply") from None


def read_yaml(path: str | Path, *, what: str = "YAML file", empty: Any = ...) -> Any:
    """A YAML file read safely. ``empty`` is returned for an empty document; without it an
    empty file is an error."""
    text = read_text(path, what=what)
    data = parse_yaml(text, path)
    if data is None:
        if empty is ...:
            raise UserFileError(path, f"is empty; a {what} must hold a mapping")
        return empty
    return data


def read_yaml_mapping(path: str | Path, *, what: str = "YAML file", allow_empty: bool = False) -> dict:
    """A YAML file whose top level is a mapping."""
    data = read_yaml(path, what=what, empty={} if allow_empty else ...)
    if not isinstance(data, dict):
        raise UserFileError(path, f"top level must be a mapping, got {type(data).__name__}")
    return data


# --------------------------------------------------------------------------- JSON

def read_json_object(path: str | Path, *, what: str = "JSON file") -> dict:
    """A JSON file whose top level is an object."""
    text = read_text(path, what=what)
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise UserFileError(path, f"not valid JSON: {exc}") from None
    except RecursionError:
        raise UserFileError(path, "JSON nested too deeply") from None
    if not isinstance(data, dict):
        raise UserFileError(path, f"top level must be a JSON object, got {type(data).__name__}")
    return data


def _similar_file(path: Path) -> str:
    """'; did you mean DIR/NAME?' for the closest name beside a missing file, or ''."""
    import difflib

    try:
        parent = path.parent if str(path.parent) else Path(".")
        names = [p.name for p in parent.iterdir() if p.is_file()] if parent.is_dir() else []
    except OSError:
        return ""
    close = difflib.get_close_matches(path.name, names, n=1, cutoff=0.75)
    return f"; did you mean {parent / close[0] if str(path.parent) not in ('', '.') else close[0]}?" if close else ""
