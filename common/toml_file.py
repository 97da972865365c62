"""Writing TOML: every file the project writes (configs, worlds, gait libraries) goes here.

``tomllib`` reads TOML but cannot write it; ``tomli_w`` writes it with TOML's own escaping,
so any string (quotes, backslashes, line ends) loads back as it was. ``tomli_w`` writes no
comments: a file's header comment is prepended here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

__all__ = ["dumps", "write", "write_text"]


def dumps(data: Mapping[str, Any], header: str = "") -> str:
    """``data`` as TOML text, after ``header`` (its lines written as ``# `` comments)."""
    text = tomli_w.dumps(data)
    if not header:
        return text
    comment = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    # A blank line between the comment and the first table, none before a plain key.
    return comment + ("\n" if text.startswith("[") else "") + text


def write(path: str | Path, data: Mapping[str, Any], header: str = "") -> Path:
    """Write ``data`` (see :func:`dumps`) to ``path`` atomically: a crash leaves the old
    file, never half of the new one. Returns the path."""
    return write_text(path, dumps(data, header))


def write_text(path: str | Path, text: str) -> Path:
    """Write TOML ``text`` to ``path`` through a temporary file renamed over it."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path
