"""Reading YAML files strictly: a key given twice in one mapping is an error (PyYAML's
``safe_load`` silently keeps the last one), and a file that is not UTF-8 text is named as
such. Used for fin.yaml (config.py) and for the node's ROS params files (ros/arguments.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

__all__ = ["YamlFileError", "load_yaml_text", "load_yaml_file"]


class YamlFileError(ValueError):
    """A YAML file that cannot be taken as given; the message names the file and the place."""


class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    pass


def _mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            first = seen[key]
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first given on line {first.line + 1})",
                key_node.start_mark)
        seen[key] = key_node.start_mark
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def load_yaml_text(text: str, source: str) -> Any:
    """Parse ``text``; YamlFileError naming ``source``, the line and the problem."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise YamlFileError(f"{source}:{where}: not valid YAML: {problem}") from exc


def load_yaml_file(path: str | Path) -> Any:
    """Read and parse a YAML file; YamlFileError naming the file when it cannot be read, is
    not UTF-8 text, or is not valid YAML (duplicate keys included)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise YamlFileError(f"cannot read {p}: {exc.strerror or exc}") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YamlFileError(f"{p} is not a YAML text file: byte 0x{raw[exc.start]:02x} at offset "
                            f"{exc.start} is not UTF-8") from exc
    return load_yaml_text(text, str(p))
