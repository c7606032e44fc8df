"""Read YAML safely and keep the line of every value, so errors can name file and line.

What one file may cost is bounded before anything is built from it: its size
(:data:`MAX_FILE_BYTES`), its nesting depth (:data:`MAX_DEPTH`), the number of alias uses
(:data:`MAX_ALIASES`) and the number of values once every alias is expanded
(:data:`MAX_NODES`); an alias that contains itself is refused; numbers are range-checked on
their text before conversion (:data:`MAX_NUMBER_CHARS`, :data:`MAX_INT`). Each refusal is a
:class:`ConfigError` naming the file and line.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import yaml

from ..exceptions import ConfigError

__all__ = [
    "Located", "load_yaml", "located_error", "MAX_FILE_BYTES", "MAX_DEPTH", "MAX_ALIASES", "MAX_NODES",
    "MAX_NUMBER_CHARS", "MAX_INT",
]  # fmt: skip

#: largest experiment or sweep file read [bytes] (the shipped ones are under 2 KB)
MAX_FILE_BYTES = 1_000_000
#: deepest nesting of mappings and lists (the shipped files nest 4 deep)
MAX_DEPTH = 32
#: most alias uses (``*name``) in one file
MAX_ALIASES = 100
#: most values (mappings, lists, scalars) once every alias is expanded
MAX_NODES = 10_000
#: longest text of a number (int or float) before conversion
MAX_NUMBER_CHARS = 64
#: largest magnitude of an integer (2**53: every integer up to it is exact as a float)
MAX_INT = 2**53

_INT_TAG = "tag:yaml.org,2002:int"
_FLOAT_TAG = "tag:yaml.org,2002:float"


@dataclass
class Located:
    """A plain value (dict, list, str, number, bool, None) with the file and line it came from."""

    value: object
    file: str
    line: int

    def where(self) -> str:
        """``file:line`` of this node, for error messages."""
        return f"{self.file}:{self.line}"

    def plain(self) -> object:
        """The value with every nested node replaced by its plain value (what the file says)."""
        v = self.value
        if isinstance(v, dict):
            return {k: x.plain() for k, x in v.items()}
        if isinstance(v, list):
            return [x.plain() for x in v]
        return v

    def __repr__(self) -> str:  # what the file says: error messages quote a node's value with !r
        return repr(self.plain())


def located_error(node: Located, message: str) -> ConfigError:
    """A :class:`ConfigError` whose message starts with the node's ``file:line``."""
    return ConfigError(f"{node.where()}: {message}")


class BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader with bounded nesting and alias uses while composing the node graph."""

    file = "<text>"

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise ConfigError(
                    f"{self.file}:{event.start_mark.line + 1}: more than {MAX_ALIASES} alias uses (*name); "
                    "write the values out"
                )
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise ConfigError(f"{self.file}:{event.start_mark.line + 1}: nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _Budget:
    def __init__(self, file: str):
        self.file = file
        self.nodes = 0
        self.active: set[int] = set()
        self.constructor = yaml.constructor.SafeConstructor()


def _number_text_ok(node: yaml.ScalarNode, file: str) -> None:
    tag = node.tag
    if tag not in (_INT_TAG, _FLOAT_TAG):
        return
    line = node.start_mark.line + 1
    if len(node.value) > MAX_NUMBER_CHARS:
        raise ConfigError(f"{file}:{line}: number {node.value[:20]}… has more than {MAX_NUMBER_CHARS} characters")


def _convert(node: yaml.Node, budget: _Budget, depth: int = 0) -> Located:
    file = budget.file
    line = node.start_mark.line + 1
    budget.nodes += 1
    if budget.nodes > MAX_NODES:
        raise ConfigError(f"{file}:{line}: more than {MAX_NODES} values once aliases are expanded")
    if depth > MAX_DEPTH:
        raise ConfigError(f"{file}:{line}: nested deeper than {MAX_DEPTH} levels (through aliases)")
    if isinstance(node, yaml.MappingNode | yaml.SequenceNode):
        if node.tag not in ("tag:yaml.org,2002:seq", "tag:yaml.org,2002:map"):
            raise ConfigError(f"{file}:{line}: cannot read value tagged {node.tag[:60]!r}")
        if id(node) in budget.active:
            raise ConfigError(f"{file}:{line}: an alias refers to a value that contains it")
        budget.active.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                return Located([_convert(v, budget, depth + 1) for v in node.value], file, line)
            out: dict[str, Located] = {}
            for k, v in node.value:
                if not isinstance(k, yaml.ScalarNode):
                    raise ConfigError(f"{file}:{k.start_mark.line + 1}: keys must be plain names")
                key = k.value
                if key in out:
                    raise ConfigError(f"{file}:{k.start_mark.line + 1}: key {key!r} appears twice")
                val = _convert(v, budget, depth + 1)
                val.line = k.start_mark.line + 1
                out[key] = val
            return Located(out, file, line)
        finally:
            budget.active.discard(id(node))
    if isinstance(node, yaml.ScalarNode):
        _number_text_ok(node, file)
        try:
            value = budget.constructor.construct_object(node)
        except (yaml.YAMLError, ValueError, OverflowError) as exc:
            raise ConfigError(f"{file}:{line}: cannot read value {node.value[:40]!r}") from exc
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INT:
            raise ConfigError(f"{file}:{line}: integer {node.value[:20]} is out of range (|n| ≤ 2**53)")
        if not isinstance(value, str | int | float | bool | type(None)):
            raise ConfigError(f"{file}:{line}: unsupported value {node.value[:40]!r} (a {type(value).__name__})")
        return Located(value, file, line)
    raise ConfigError(f"{file}:{line}: unsupported YAML node")  # pragma: no cover


def load_yaml(path: str | os.PathLike | None = None, text: str | None = None, name: str | None = None) -> Located:
    """Parse one YAML document (from ``path`` or ``text``) into :class:`Located` values.

    Uses PyYAML's safe composer (no Python objects are ever constructed from the file), with the
    bounds of this module's constants.
    """
    if text is None:
        if path is None:
            raise ConfigError("load_yaml needs a path or a text")
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise ConfigError(f"cannot read {os.fspath(path)!r}: {exc.strerror or exc}") from exc
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{os.fspath(path)}: not a UTF-8 text file") from exc
        except ValueError as exc:  # e.g. a NUL byte in the path
            raise ConfigError(f"cannot read {os.fspath(path)!r}: {exc}") from exc
    file = name or (os.fspath(path) if path is not None else "<text>")
    if len(text) > MAX_FILE_BYTES:
        raise ConfigError(f"{file}: larger than {MAX_FILE_BYTES} characters; an experiment file is a few KB")
    loader = None
    try:
        loader = BoundedLoader(text)
        loader.file = file
        node = loader.get_single_node()
    except ConfigError:
        raise
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{file}:{mark.line + 1}" if mark is not None else file
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        # where the unfinished construct began (an unclosed '[' or '{'), when that is another line
        context, start = getattr(exc, "context", None), getattr(exc, "context_mark", None)
        if context and start is not None and (mark is None or start.line != mark.line):
            problem += f"; {context.removeprefix('while ')} that began at line {start.line + 1}"
        raise ConfigError(f"{where}: malformed YAML ({problem})") from exc
    except Exception as exc:  # PyYAML raises a few non-YAMLError types on hostile input
        raise ConfigError(f"{file}: malformed YAML ({type(exc).__name__})") from exc
    finally:
        if loader is not None:
            loader.dispose()
    if node is None:
        raise ConfigError(f"{file}: the file is empty")
    return _convert(node, _Budget(file))
