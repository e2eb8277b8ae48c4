"""Command-line options made from the config dataclasses, so the CLI and Python expose the same fields.

Every field of :class:`~igx_lite.env.GameConfig` and :class:`~igx_lite.maddpg.MADDPGConfig`
becomes an option (``lr_actor`` -> ``--lr-actor``), with the field's docstring as its help.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import textwrap
import typing

INT64_MAX = 2**63 - 1
"""The largest integer an option takes: what numpy and torch hold in one int64."""


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of a dataclass (read from its source)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    docs = {}
    for node, after in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant):
            docs[node.target.id] = " ".join(str(after.value.value).split())
    return docs


def _parse_value(kind):
    def parse(text: str):  # argparse names a failed conversion by this function's __name__
        if kind is bool:
            if text.lower() not in ("1", "0", "true", "false", "yes", "no"):
                raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")
            return text.lower() in ("1", "true", "yes")
        if kind == "optional_float":  # a number, or "none"
            return None if text.lower() == "none" else float(text)
        value = kind(text)
        if kind is int and abs(value) > INT64_MAX:
            raise argparse.ArgumentTypeError(f"expected an integer of at most 2^63 - 1, got {text!r}")
        return value

    parse.__name__ = {"optional_float": "number or 'none'", bool: "true/false"}.get(kind, getattr(kind, "__name__", "value"))
    return parse


def add_config_options(parser: argparse.ArgumentParser, cls: type, title: str, skip=(), rename=None) -> list[str]:
    """Add ``--field`` options for every field of ``cls`` (defaults None = keep the config's default)."""
    group = parser.add_argument_group(title)
    docs, hints, rename = field_docs(cls), typing.get_type_hints(cls), rename or {}
    names = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        hint = hints[f.name]
        optional_float = set(typing.get_args(hint)) == {float, type(None)}
        kind = "optional_float" if optional_float else (int if hint is int else float if hint is float else bool if hint is bool else str)
        flag = "--" + rename.get(f.name, f.name).replace("_", "-")
        group.add_argument(flag, dest=f"{cls.__name__}.{f.name}", type=_parse_value(kind), default=None,
                           metavar=f.name.upper(), help=f"{docs.get(f.name, '')} (default: {f.default})")
        names.append(f.name)
    return names


def config_overrides(args: argparse.Namespace, cls: type) -> dict:
    """The fields of ``cls`` given on the command line."""
    prefix = cls.__name__ + "."
    return {k[len(prefix):]: v for k, v in vars(args).items() if k.startswith(prefix) and v is not None}
