"""`frankctl config show|keys`: the resolved config, and every valid key from the one schema."""
from __future__ import annotations

import re
import types
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Iterator, Literal, Optional, Union, get_args, get_origin

import typer

if TYPE_CHECKING:  # pydantic is imported by the commands that use it: `frankctl --help` must not wait for it
    from pydantic import BaseModel

from frankctl.cli.common import ROBOT_HELP, user_errors, warn_implausible, with_robot

config_app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                         help="Show a config as frankctl resolves it, or list the valid keys.")


def _type_name(annotation: Any) -> str:
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is Annotated:
        return _type_name(args[0])
    if origin is Literal:
        return "|".join(str(a) for a in args)
    if origin in (Union, types.UnionType):
        return " | ".join(_type_name(a) for a in args)
    if origin in (list, dict):
        return f"{origin.__name__}[{', '.join(_type_name(a) for a in args)}]"
    if annotation is type(None):
        return "None"
    return annotation.__name__ if isinstance(annotation, type) else str(annotation)


# Units the names carry (the naming rule: units in names or docstrings).
_SUFFIX_UNITS = {"_ticks": "ticks", "_s": "s", "_deg": "deg", "_hz": "Hz", "_ms": "ms", "_pct": "%", "_m": "m"}


def _unit(name: str, description: str, model: type[BaseModel]) -> str:
    from frankctl.params import _UNITS, RobotParams

    if model is RobotParams and name in _UNITS:
        return _UNITS[name] or "-"
    m = re.search(r"\[([^\]]+)\]", description or "")
    if m:
        return m.group(1)
    return next((u for suffix, u in _SUFFIX_UNITS.items() if name.endswith(suffix)), "")


def schema_rows(model: type[BaseModel], prefix: str = "") -> Iterator[tuple[str, str, str, str, str]]:
    """(dotted key, type, unit, default, description) for every leaf of ``model``, in order."""
    from pydantic_core import PydanticUndefined

    from frankctl.config.load import _submodel

    for name, field in model.model_fields.items():
        key = f"{prefix}{name}"
        sub = _submodel(field.annotation)
        if sub is not None:
            yield from schema_rows(sub, key + ".")
            continue
        if field.default_factory is not None:
            default = repr(field.default_factory())
        elif field.default is PydanticUndefined:
            default = "(required)"
        else:
            default = "None" if field.default is None else repr(field.default)
        desc = field.description or ""
        yield key, _type_name(field.annotation), _unit(name, desc, model), default, desc


@config_app.command("keys")
def keys_cmd(
    grep: Optional[str] = typer.Argument(None, help="only keys whose name or meaning contains this text, e.g. poles, spring", show_default=False),
) -> None:
    """List every config key with its type, unit, default and meaning (from the schema).

    TEXT matches the key or its meaning: `config keys spring` finds the robot's spring
    constants, `config keys noise` every noise setting."""
    from frankctl.config.schema import ExperimentConfig

    g = (grep or "").lower()
    rows = [r for r in schema_rows(ExperimentConfig) if g in r[0].lower() or g in r[4].lower()]
    if not rows:
        from frankctl.cli.common import error_line

        error_line(f"no config key or meaning contains {grep!r} (frankctl config keys lists them all)")
        raise typer.Exit(2)
    # Plain aligned columns, not a rich table: one key per line stays greppable and pipeable.
    head = ("key", "type", "unit", "default")
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)) + "  meaning")
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r[:4], widths)) + "  " + r[4])


@config_app.command("show")
def show_cmd(
    config: Path = typer.Argument(..., help="experiment config YAML, e.g. configs/apex_height.yaml",
                                  show_default=False),
    set_: list[str] = typer.Option([], "--set", metavar="KEY=VALUE",
                                   help="override a config value: dotted.key=value (repeatable)"),
    robot: Optional[Path] = typer.Option(None, "--robot", metavar="FILE", help=ROBOT_HELP),
    seed: Optional[int] = typer.Option(None, "--seed", help="random seed"),
) -> None:
    """Print the config as a run would use it: robot file read, overrides applied, every default explicit."""
    from frankctl.config.load import dump_config, load_experiment

    with user_errors():
        cfg, _ = load_experiment(config, with_robot(set_, robot), seed)
        warn_implausible(cfg)
    print(dump_config(cfg), end="")
