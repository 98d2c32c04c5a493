"""Config dataclasses from plain dicts (JSON files, `--set` overrides): the nested groups rebuilt,
JSON lists as the tuples the fields declare, and in strict mode every value checked against its
field's type with an error that names the field and shows a valid value."""

from __future__ import annotations

import dataclasses
import types
import typing

from warp_nutbolt.config.errors import ConfigError


def config_from_dict(cls, data: dict, strict: bool = False, where: str = ""):
    """Rebuild a (nested, frozen) config dataclass from `dataclasses.asdict` output, e.g. the
    `sim_config` of an episode file; JSON lists become the tuples the fields declare. Missing
    fields keep their defaults, so a partial dict is an override. `strict` refuses names the
    dataclass does not have (user input) instead of skipping them (files of older versions)."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if strict and unknown:
        raise ConfigError(f"unknown setting(s) {', '.join(where + k for k in unknown)}; {cls.__name__} has {', '.join(where + n for n in sorted(names))}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value, hint = data[f.name], hints[f.name]
        if dataclasses.is_dataclass(hint):
            if not (dataclasses.is_dataclass(value) or isinstance(value, dict)):
                raise ConfigError(f"{where}{f.name} is a group of settings, not a value: set one of its fields, e.g. {where}{f.name}.NAME=VALUE")
            value = value if dataclasses.is_dataclass(value) else config_from_dict(hint, value, strict, f"{where}{f.name}.")
        else:
            if isinstance(value, list):
                value = tuple(value)
            if strict and not _has_type(value, hint):
                raise ConfigError(f"{where}{f.name}={value!r}: expected {_type_name(hint)} (in JSON, e.g. {where}{f.name}={_example(hint)})")
        kwargs[f.name] = value
    return cls(**kwargs)


def _has_type(value, hint) -> bool:
    """Whether `value` fits the field type `hint` (the few kinds our configs use; bool is not a
    number here, an int is a float)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_has_type(value, a) for a in args)
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_has_type(v, args[0]) for v in value)
        return len(value) == len(args) and all(_has_type(v, a) for v, a in zip(value, args))
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True  # a kind not listed above is left to the dataclass's own checks


_PLURAL = {float: "numbers", int: "integers", str: "strings", bool: "booleans"}


def _type_name(hint) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in args)
    if hint is type(None):
        return "null"
    if origin is tuple:
        return f"a list of {_PLURAL.get(args[0], 'values')}" if len(args) == 2 and args[1] is Ellipsis else f"a list of {len(args)} numbers"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string", dict: "an object"}.get(hint, str(hint))


def _example(hint) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return _example(next(a for a in args if a is not type(None)))
    if origin is tuple:
        return "[" + ", ".join(_example(a) for a in (args[:1] * 2 if args[-1] is Ellipsis else args)) + "]"
    return {bool: "true", int: "3", float: "0.5", str: '"text"', dict: "{}"}.get(hint, "...")
