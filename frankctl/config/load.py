"""Experiment configs from files: the YAML read, ``--set`` overrides applied, the robot file
resolved, and validation errors phrased for users (docs/limits.md).

A config names its robot parameter file (``robot: frank.yaml``, relative to the config) or
inlines the parameters; the file is read first, so ``--set robot.k=2400`` overrides a value in
it. Unknown keys are rejected everywhere. Errors carry the dotted key, the value and the rule.
"""
from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any, Callable

import yaml
from pydantic import BaseModel, ValidationError

from frankctl.config.schema import ExperimentConfig, KeyedError
from frankctl.userfiles import ConfigError, UserFileError, parse_yaml, read_yaml_mapping, shorten


def _read_yaml(path: Path, what: str = "config file") -> dict:
    """A user YAML file as a mapping (frankctl.userfiles: size, encoding, alias and type rules)."""
    return read_yaml_mapping(path, what=what)


def parse_override(text: str) -> tuple[list[str], Any]:
    """'a.b.2=value' -> (['a', 'b', '2'], parsed value); the value is read as YAML."""
    if "=" not in text:
        raise ConfigError([f"--set {text!r}: expected dotted.key=value"])
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError([f"--set {text!r}: empty key"])
    value = parse_yaml(raw, f"--set {key}") if raw.strip() else ""
    return key.split("."), value


def apply_override(data: dict, parts: list[str], value: Any) -> None:
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        nxt = node[int(part)] if isinstance(node, list) and part.isdigit() and int(part) < len(node) else (
            node.get(part) if isinstance(node, dict) else None)
        if nxt is None:
            if not isinstance(node, dict):
                raise ConfigError([f"--set {'.'.join(parts)}: '{'.'.join(parts[:i + 1])}' is not a mapping"])
            nxt = node[part] = {}
        node = nxt
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ConfigError([f"--set {'.'.join(parts)}: index {last} out of range (list has {len(node)} items)"])
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ConfigError([f"--set {'.'.join(parts)}: parent is not a mapping"])


# The robot files shipped with frankctl (configs/frank.yaml): where a copied config's
# ``robot: frank.yaml`` is looked up when there is no such file next to the copy.
SHIPPED_CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _default_note(text: str) -> None:
    import sys

    print(f"note: {text}", file=sys.stderr, flush=True)


def resolve_robot_file(name: str, base: Path, config: Path | None,
                       on_note: Callable[[str], None] | None = None) -> Path:
    """The robot parameter file that ``robot: NAME`` in a config in folder ``base`` means.

    A relative name resolves next to the config. A config copied elsewhere without its robot
    file (``robot: frank.yaml``) falls back to the shipped configs/ file of that name, with a
    note saying so; anything else that does not exist is an error with a hint (docs/sysid.md)."""
    path = Path(name).expanduser()
    here = (base / path).resolve()
    if here.exists() or path.is_absolute():
        return here
    shipped = (SHIPPED_CONFIGS / path).resolve()
    if shipped.is_file():
        (on_note or _default_note)(f"robot file {name} is not next to {config or base}; "
                                   f"using the shipped {shipped}")
        return shipped
    raise UserFileError(here, f"robot parameter file not found (robot: {name} in {config or base} is read "
                              "relative to that config's folder); give its path, or pass --robot FILE")


def _resolve_robot(data: dict, base: Path, config: Path | None = None,
                   on_note: Callable[[str], None] | None = None) -> None:
    robot = data.get("robot")
    if isinstance(robot, str):
        data["robot"] = _read_yaml(resolve_robot_file(robot, base, config, on_note), "robot parameter file")


def robot_override(path: str | Path) -> str:
    """The `--set` text for ``--robot FILE``: robot=<absolute path>, so it reads the same anywhere."""
    return f"robot={Path(path).expanduser().resolve()}"


def _split_robot_files(overrides: list[str]) -> tuple[list[Any], list[tuple[list[str], Any]]]:
    """`--set robot=FILE` (a whole robot file) apart from the dotted overrides.

    The files are read first and the dotted overrides applied on top whatever the order on the
    command line, so ``--robot fitted.yaml --set robot.k=2400`` and the reverse mean the same."""
    files, dotted = [], []
    for text in overrides:
        parts, value = parse_override(text)
        if parts == ["robot"] and isinstance(value, str) and value:
            files.append(value)
        else:
            dotted.append((parts, value))
    return files, dotted


def _submodel(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside an annotation (``X``, ``X | None``), or None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _submodel(arg)
        if found is not None:
            return found
    return None


def known_keys(model: type[BaseModel], parents: tuple) -> list[str]:
    """The keys allowed at the mapping ``parents`` (a pydantic error loc) below ``model``."""
    node: type[BaseModel] | None = model
    for part in parents:
        field = node.model_fields.get(str(part)) if node is not None else None
        node = _submodel(field.annotation) if field is not None else None
        if node is None:
            return []
    return list(node.model_fields)


def did_you_mean(name: str, candidates: list[str]) -> str:
    """'; did you mean 'x'?' for the closest candidate (difflib), or ''."""
    import difflib

    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def _union_tag(part: Any) -> bool:
    """A loc element pydantic adds for a union member ('list[int]', 'SeedRange'), not a key."""
    return isinstance(part, str) and ("[" in part or part[:1].isupper())


def _prune_union_branches(errors: list[dict]) -> list[dict]:
    """Of a union's failed members, keep the one the user meant: a member that failed only on
    the input's type (a list member given a mapping) did not match at all, so its message
    ("Input should be a valid list") is noise beside the member that did."""
    by_base: dict[tuple, list[dict]] = {}
    for e in errors:
        loc = tuple(e["loc"])
        i = next((k for k, part in enumerate(loc) if _union_tag(part)), None)
        by_base.setdefault(loc[:i] if i is not None else loc, []).append(e)
    out = []
    for group in by_base.values():
        tagged = [e for e in group if any(_union_tag(p) for p in e["loc"])]
        meant = [e for e in tagged if not e["type"].endswith("_type")] if tagged else []
        for e in group:
            if tagged and meant and e in tagged and e not in meant:
                continue
            out.append({**e, "loc": tuple(p for p in e["loc"] if not _union_tag(p))})
    return out


def format_validation_error(exc: ValidationError, data: dict, model: type[BaseModel] | None = None) -> list[str]:
    """One line for the user: the first problem (key, value, rule), and how many more there are.
    Unknown keys are named without their values (a wrong file named as ``robot:`` must not
    have its contents echoed), and several under one parent are one problem."""
    lines: list[str] = []
    unknown: dict[str, list[str]] = {}
    for err in _prune_union_branches(exc.errors()):
        ctx_err = (err.get("ctx") or {}).get("error")
        # terrain.py's rules carry key, value, rule the same way (it sits below config)
        if isinstance(ctx_err, KeyedError) or (isinstance(ctx_err, ValueError) and
                                               all(hasattr(ctx_err, a) for a in ("key", "value", "rule"))):
            lines.append(f"{ctx_err.key} = {shorten(ctx_err.value)}: {ctx_err.rule}")
            continue
        key = ".".join(str(x) for x in err["loc"]) or "(top level)"
        value = err.get("input")
        rule = err["msg"]
        if err["type"] == "extra_forbidden":
            parent = ".".join(str(x) for x in err["loc"][:-1])
            if parent not in unknown:
                unknown[parent] = []
                lines.append(("unknown", parent))  # placeholder: filled once every key is known
            unknown[parent].append(str(err["loc"][-1]))
            continue
        elif err["type"] == "missing":
            lines.append(f"{key}: required key is missing")
            continue
        if rule.startswith("Value error, "):
            rule = rule[len("Value error, "):]
        if not err["loc"] and re.match(r"^[\w.]+ = ", rule):  # a whole-file rule that names its own key
            lines.append(rule)
            continue
        shown = "{...}" if isinstance(value, dict) and len(repr(value)) > 80 else shorten(value)
        lines.append(f"{key} = {shown}: {rule}")
    text = []
    for line in lines:
        if isinstance(line, tuple):
            parent = line[1]
            keys = unknown[parent]
            where = f"{parent}." if parent else ""
            if len(keys) == 1:
                hint = ""
                if model is not None:
                    hint = did_you_mean(keys[0], known_keys(model, tuple(parent.split(".")) if parent else ()))
                text.append(f"{where}{keys[0]}: unknown key{hint}")
            else:
                shown = ", ".join(keys[:6]) + (", ..." if len(keys) > 6 else "")
                text.append(f"{parent or '(top level)'}: {len(keys)} unknown keys ({shown}); "
                            f"is this the file you meant?")
        else:
            text.append(line)
    if len(text) > 1:
        return [f"{text[0]} (and {len(text) - 1} more problem{'s' if len(text) > 2 else ''})"]
    return text


def validate(data: dict, model: type[BaseModel] = None) -> BaseModel:
    """Validate a config dict with ``model`` (default ExperimentConfig), phrasing errors for users."""
    model = model or ExperimentConfig
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, data, model)) from None


def _resolve_terrain(data: dict, base: Path) -> None:
    """``terrain: FILE`` read (relative to ``base``) into the section it names."""
    terrain = data.get("terrain")
    if isinstance(terrain, str):
        from frankctl.terrain import load_terrain_file

        data["terrain"] = load_terrain_file((base / Path(terrain).expanduser()).resolve())


def load_config(path: str | Path, model: type[BaseModel], overrides: list[str] | None = None,
                seed: int | None = None, on_note: Callable[[str], None] | None = None) -> tuple[BaseModel, dict]:
    """Read a YAML config whose ``robot:`` may name a parameter file (relative to it), apply
    ``--set`` overrides (``robot=FILE`` first) and the seed, validate with ``model``; returns
    (config, raw dict). ``on_note`` gets notes such as a robot file fallback (default: stderr)."""
    path = Path(path)
    data = _read_yaml(path)
    robot_files, dotted = _split_robot_files(overrides or [])
    if not robot_files:  # a robot file given on the command line replaces the config's unread
        _resolve_robot(data, path.parent, path, on_note)
    _resolve_terrain(data, path.parent)
    data = copy.deepcopy(data)
    for name in robot_files:
        # relative to where the command runs: the user typed it
        data["robot"] = _read_yaml(Path(name).expanduser().resolve(), "robot parameter file")
    for parts, value in dotted:
        apply_override(data, parts, value)
    _resolve_terrain(data, Path.cwd())  # --set terrain=FILE: relative to where the command runs
    if seed is not None:
        data["seed"] = seed
    return validate(data, model), data


def load_experiment(path: str | Path, overrides: list[str] | None = None, seed: int | None = None,
                    on_note: Callable[[str], None] | None = None) -> tuple[ExperimentConfig, dict]:
    """Read, resolve, override and validate an experiment config; returns (config, raw dict)."""
    return load_config(path, ExperimentConfig, overrides, seed, on_note)


def dump_config(cfg: ExperimentConfig) -> str:
    """The resolved config as YAML (every default made explicit)."""
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
