"""A tiny dataclass -> argparse bridge (cleanrl style): each field becomes ``--field-name`` with the
field's default, and the string literal written under the field becomes its ``--help`` text."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import textwrap
import types
from collections.abc import Sequence
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

__all__ = ["add_dataclass_arguments", "dataclass_from_args", "field_docs", "parse_dataclass", "parse_seeds"]

T = TypeVar("T")


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass: the string literal right after each field."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):  # no source (frozen app, REPL): no help text, still works
        return {}
    body = ast.parse(source).body[0]
    docs: dict[str, str] = {}
    if not isinstance(body, ast.ClassDef):
        return docs
    statements = body.body
    for stmt, following in itertools.pairwise(statements):
        if (
            isinstance(stmt, ast.AnnAssign)
            and isinstance(stmt.target, ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            docs[stmt.target.id] = " ".join(following.value.value.split())
    return docs


def add_dataclass_arguments(parser: argparse.ArgumentParser, cls: type, title: str | None = None) -> None:
    """Add one ``--name`` option per field of dataclass ``cls`` (bool, int, float, str and
    ``int | None`` fields), in an argument group titled ``title`` (default: the class name)."""
    _add_fields(parser.add_argument_group(title or cls.__name__), cls)


def parse_dataclass(cls: type[T], argv: Sequence[str] | None, description: str) -> T:
    """A whole command line made of ``cls``'s fields: ``--help`` lists them as the parser's own
    options (no group), so a script whose flags are one dataclass needs nothing else."""
    parser = argparse.ArgumentParser(description=description)
    _add_fields(parser, cls)
    return dataclass_from_args(cls, parser.parse_args(argv))


def _add_fields(container: argparse._ActionsContainer, cls: type) -> None:
    hints = get_type_hints(cls)
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        if _is_optional_int(kind):  # ``--max-cycles 7`` -> 7; absent -> the default (None)
            kind = int
        if kind not in (bool, int, float, str):
            raise ValueError(
                f"add_dataclass_arguments: field {cls.__name__}.{f.name} has unsupported type {kind}"
            )
        flag = "--" + f.name.replace("_", "-")
        help_text = docs.get(f.name, "")  # the parser's formatter appends the default
        if kind is bool:
            container.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=f.default, help=help_text
            )
        else:
            container.add_argument(flag, type=kind, default=f.default, help=help_text, dest=f.name)


def _is_optional_int(kind: Any) -> bool:
    """``int | None`` (or ``Optional[int]``): parsed as an int, ``None`` only as the default."""
    return get_origin(kind) in (Union, types.UnionType) and set(get_args(kind)) == {int, type(None)}


def dataclass_from_args(cls: type[T], args: argparse.Namespace) -> T:
    """Build ``cls`` from the parsed options that :func:`add_dataclass_arguments` added."""
    values: dict[str, Any] = {f.name: getattr(args, f.name) for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    return cls(**values)


def parse_seeds(text: str) -> list[int]:
    """``--seeds``: ``N`` means seeds ``0..N-1``; ``a,b,c`` an explicit list; ``a-b`` the
    inclusive range. A single seed other than 0 is written with a comma: ``7,``."""
    text = text.strip()
    try:
        if "," in text:
            seeds = [int(s) for s in text.split(",") if s.strip()]
        elif "-" in text.lstrip("-"):
            lo, hi = text.split("-", 1)
            seeds = list(range(int(lo), int(hi) + 1))
        else:
            count = int(text)
            if count < 1:
                raise argparse.ArgumentTypeError(f"a count must be at least 1, got {text!r}")
            seeds = list(range(count))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a count N, a list a,b,c or a range a-b, got {text!r}"
        ) from None
    if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds
