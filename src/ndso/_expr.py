"""Safe evaluation of the tiny arithmetic used in data files ("-pi/4", "3*pi/4", "0.1").

Bounded: an expression has at most :data:`MAX_EXPR_CHARS` characters and nests at most
:data:`MAX_EXPR_DEPTH` operations deep; its integer literals have at most 2**53 in magnitude.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable
from typing import Any

from .exceptions import ConfigError

_BINOPS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}
_UNOPS: dict[type, Callable[[Any], Any]] = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_NAMES = {"pi": math.pi}
#: longest expression text accepted (the shipped files use at most a dozen characters)
MAX_EXPR_CHARS = 200
#: deepest nesting of operations in an expression
MAX_EXPR_DEPTH = 20
#: largest magnitude of an integer literal (exact as a float)
MAX_EXPR_INT = 2**53


def number(value: object, where: str = "value") -> float:
    """Return a float from a number or a string such as ``"-pi/4"`` (only + - * / and pi)."""
    if isinstance(value, bool):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    if isinstance(value, int):
        if abs(value) > MAX_EXPR_INT:
            raise ConfigError(f"{where}: integer {str(value)[:20]}… is out of range (|n| ≤ 2**53)")
        return float(value)
    if isinstance(value, float):
        return value
    if not isinstance(value, str):
        raise ConfigError(f"{where}: expected a number or an expression like '-pi/4', got {value!r}")
    if len(value) > MAX_EXPR_CHARS:
        raise ConfigError(f"{where}: expression {value[:20]!r}… is longer than {MAX_EXPR_CHARS} characters")
    shown = repr(value) if len(value) <= 60 else repr(value[:60]) + "…"
    try:
        tree = ast.parse(value.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError, OverflowError) as exc:
        raise ConfigError(f"{where}: cannot read {shown} as a number or expression") from exc

    def ev(node: ast.AST, depth: int) -> float:
        if depth > MAX_EXPR_DEPTH:
            raise ConfigError(f"{where}: {shown} nests deeper than {MAX_EXPR_DEPTH} operations")
        if isinstance(node, ast.Expression):
            return ev(node.body, depth)
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float) and not isinstance(node.value, bool):
            if isinstance(node.value, int) and abs(node.value) > MAX_EXPR_INT:
                raise ConfigError(f"{where}: integer in {shown} is out of range (|n| ≤ 2**53)")
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in _NAMES:
            return _NAMES[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](ev(node.left, depth + 1), ev(node.right, depth + 1))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNOPS:
            return _UNOPS[type(node.op)](ev(node.operand, depth + 1))
        raise ConfigError(f"{where}: {shown} may only use numbers, pi and + - * /")

    try:
        return ev(tree, 0)
    except ZeroDivisionError as exc:
        raise ConfigError(f"{where}: {shown} divides by zero") from exc
    except OverflowError as exc:
        raise ConfigError(f"{where}: {shown} is out of range") from exc


def numbers(values: object, where: str = "value") -> list[float]:
    """A list of :func:`number` values."""
    if not isinstance(values, list | tuple):
        raise ConfigError(f"{where}: expected a list of numbers, got {values!r}")
    return [number(v, f"{where}[{i}]") for i, v in enumerate(values)]
