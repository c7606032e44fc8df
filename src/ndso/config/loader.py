"""Read YAML safely and keep the line of every value, so errors can name file and line."""

from __future__ import annotations

import os
from dataclasses import dataclass

import yaml

from ..exceptions import ConfigError

__all__ = ["Located", "load_yaml", "located_error"]


@dataclass
class Located:
    """A plain value (dict, list, str, number, bool, None) with the file and line it came from."""

    value: object
    file: str
    line: int

    def where(self) -> str:
        return f"{self.file}:{self.line}"


def located_error(node: Located, message: str) -> ConfigError:
    return ConfigError(f"{node.where()}: {message}")


def _convert(node: yaml.Node, file: str) -> Located:
    line = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Located] = {}
        for k, v in node.value:
            if not isinstance(k, yaml.ScalarNode):
                raise ConfigError(f"{file}:{k.start_mark.line + 1}: keys must be plain names")
            key = k.value
            if key in out:
                raise ConfigError(f"{file}:{k.start_mark.line + 1}: key {key!r} appears twice")
            val = _convert(v, file)
            val.line = k.start_mark.line + 1
            out[key] = val
        return Located(out, file, line)
    if isinstance(node, yaml.SequenceNode):
        return Located([_convert(v, file) for v in node.value], file, line)
    if isinstance(node, yaml.ScalarNode):
        try:
            value = yaml.constructor.SafeConstructor().construct_object(node)
        except yaml.YAMLError as exc:
            raise ConfigError(f"{file}:{line}: cannot read value {node.value!r}") from exc
        return Located(value, file, line)
    raise ConfigError(f"{file}:{line}: unsupported YAML node")  # pragma: no cover


def load_yaml(path: str | os.PathLike | None = None, text: str | None = None, name: str | None = None) -> Located:
    """Parse one YAML document (from ``path`` or ``text``) into :class:`Located` values.

    Uses PyYAML's safe composer: no Python objects are ever constructed from the file.
    """
    if text is None:
        if path is None:
            raise ConfigError("load_yaml needs a path or a text")
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except OSError as exc:
            raise ConfigError(f"cannot read {os.fspath(path)!r}: {exc.strerror}") from exc
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{os.fspath(path)}: not a UTF-8 text file") from exc
    file = name or (os.fspath(path) if path is not None else "<text>")
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{file}:{mark.line + 1}" if mark is not None else file
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{where}: malformed YAML ({problem})") from exc
    except Exception as exc:  # PyYAML raises a few non-YAMLError types on hostile input
        raise ConfigError(f"{file}: malformed YAML ({type(exc).__name__})") from exc
    if node is None:
        raise ConfigError(f"{file}: the file is empty")
    return _convert(node, file)
