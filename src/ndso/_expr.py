"""Safe evaluation of the tiny arithmetic used in data files ("-pi/4", "3*pi/4", "0.1")."""

from __future__ import annotations

import ast
import math
import operator

from .exceptions import ConfigError

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}
_UNOPS = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_NAMES = {"pi": math.pi}


def number(value: object, where: str = "value") -> float:
    """Return a float from a number or a string such as ``"-pi/4"`` (only + - * / and pi)."""
    if isinstance(value, bool):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    if isinstance(value, int | float):
        return float(value)
    if not isinstance(value, str):
        raise ConfigError(f"{where}: expected a number or an expression like '-pi/4', got {value!r}")
    try:
        tree = ast.parse(value.strip(), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{where}: cannot read {value!r} as a number or expression") from exc

    def ev(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float) and not isinstance(node.value, bool):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in _NAMES:
            return _NAMES[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNOPS:
            return _UNOPS[type(node.op)](ev(node.operand))
        raise ConfigError(f"{where}: {value!r} may only use numbers, pi and + - * /")

    try:
        return ev(tree)
    except ZeroDivisionError as exc:
        raise ConfigError(f"{where}: {value!r} divides by zero") from exc


def numbers(values: object, where: str = "value") -> list[float]:
    """A list of :func:`number` values."""
    if not isinstance(values, list | tuple):
        raise ConfigError(f"{where}: expected a list of numbers, got {values!r}")
    return [number(v, f"{where}[{i}]") for i, v in enumerate(values)]
