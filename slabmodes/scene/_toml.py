"""Reading TOML with the line of every key, so validation messages can point at it (private).

``tomllib`` returns plain dicts without positions.  A light scan of the text
maps every key path (``("slab", 1, "layers")`` for the second ``[[slab]]``
table) to the line it is written on; inline tables and values spanning several
lines fall back to the line of the enclosing key.
"""
from __future__ import annotations

import re

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.9/3.10
    import tomli as tomllib

from ..errors import SceneError

__all__ = ["parse_toml", "key_lines"]

_HEADER = re.compile(r"^\s*(\[\[?)\s*(.+?)\s*(\]\]?)\s*(#.*)?$")
_KEY = re.compile(r"""^\s*((?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'))*)\s*=(.*)$""")


def _split_dotted(text: str) -> list[str]:
    parts = re.findall(r"""[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'""", text)
    return [p[1:-1] if p[:1] in "\"'" else p for p in parts]


def _open_brackets(value: str) -> int:
    """Net count of unclosed ``[`` / ``{`` in a value, ignoring strings and comments."""
    depth = 0
    quote = None
    for ch in value:
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            break
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
    return depth


def key_lines(text: str) -> dict[tuple, int]:
    """``{key path: 1-based line}`` of every table header and key in ``text``."""
    lines: dict[tuple, int] = {}
    table: tuple = ()
    array_counts: dict[tuple, int] = {}
    depth = 0
    for number, line in enumerate(text.splitlines(), start=1):
        if depth > 0:  # inside a multi-line array or inline table
            depth += _open_brackets(line)
            continue
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        header = _HEADER.match(line)
        if header and not _KEY.match(line):
            names = _split_dotted(header.group(2))
            # A header below an array of tables refers to its last element.
            path: tuple = ()
            for name in names:
                path = path + (name,)
                if path in array_counts and len(path) < len(names):
                    path = path + (array_counts[path] - 1,)
            if header.group(1) == "[[":
                array_counts[path] = array_counts.get(path, 0) + 1
                path = path + (array_counts[path] - 1,)
            table = path
            lines.setdefault(table, number)
            continue
        key = _KEY.match(line)
        if key:
            path = table + tuple(_split_dotted(key.group(1)))
            lines.setdefault(path, number)
            depth = max(0, _open_brackets(key.group(2)))
    return lines


def parse_toml(text: str, source: str) -> dict:
    """Parse TOML text; a syntax error becomes a :class:`SceneError` naming ``source`` and the line."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: not valid TOML: {exc}") from None
