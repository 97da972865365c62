"""What a file given to a ``terresoro gaits`` command is, and which command takes it.

A new user hands a demo log to ``gaits learn`` or a tour log to ``gaits synthesize
--primitives``; without a look at the file first the answer is a decoding error
(``'utf-8' codec can't decode byte 0x89``). :func:`sniff` reads a file's first bytes (and,
for JSON, TOML and NumPy archives, the keys that name the format) and :func:`expect`
refuses a file of the wrong kind with a sentence saying what it is and which command
takes it.
"""

from __future__ import annotations

import json
import tomllib
import zipfile
from collections.abc import Iterable
from pathlib import Path

__all__ = ["FileKindError", "KINDS", "sniff", "expect"]

MCAP_MAGIC = b"\x89MCAP0\r\n"

# kind -> (what it is, which command takes it)
KINDS: dict[str, tuple[str, str]] = {
    "mcap": (
        "an MCAP log (a recording: `terresoro record`, `demo`, `gaits tour`)",
        "`terresoro gaits learn LOG -o primitives.json` turns a recorded Euler tour into a "
        "primitives file; `terresoro log info LOG` says what it holds",
    ),
    "foxglove": (
        "a Foxglove export (`terresoro log export --foxglove`: JSON for viewers, not the "
        "recorder's msgpack log)",
        "the commands read the recorder's log it was exported from",
    ),
    "primitives": (
        "a primitives file (the edge weights `terresoro gaits learn` writes)",
        "`terresoro gaits synthesize --primitives FILE` turns it into a gait library",
    ),
    "reference": (
        "a reference-format primitives table (.npz: trials x edges x 3)",
        "`terresoro gaits synthesize --primitives FILE` and `gaits learn FILE` take it",
    ),
    "library": (
        "a gait library (TOML: [[gait]] tables)",
        "`terresoro demo --gaits FILE`, `plan --gaits FILE` and `gaits characterize "
        "--library FILE` take it",
    ),
    "npz": (
        "a NumPy archive (.npz: raw tracking, state orders or gait runs)",
        "`terresoro gaits learn --euler-npz FILE... --state-orders FILE` and `gaits "
        "characterize --gait-npz FILE` take the reference's raw files",
    ),
    "json": ("a JSON file", ""),
    "toml": ("a TOML file", ""),
    "text": ("a text file", ""),
    "binary": ("a binary file of no format the gaits commands read", ""),
    "folder": ("a folder", ""),
    "missing": ("missing (no such file)", ""),
}


class FileKindError(ValueError):
    """A file of another kind than the argument takes; the text says what it is."""


def _npz_kind(path: Path) -> str:
    try:
        with zipfile.ZipFile(path) as z:
            names = {n.removesuffix(".npy") for n in z.namelist()}
    except (OSError, zipfile.BadZipFile):
        return "binary"
    return "reference" if "primitives" in names else "npz"


def _mcap_library(path: Path) -> str:
    """The writer named in an MCAP file's header record (opcode 1: profile, library)."""
    try:
        with open(path, "rb") as f:
            data = f.read(4096)
        at = len(MCAP_MAGIC)
        if data[at] != 0x01:
            return ""
        at += 9  # opcode, record length (u64)
        n = int.from_bytes(data[at : at + 4], "little")
        at += 4 + n  # the profile
        n = int.from_bytes(data[at : at + 4], "little")
        return data[at + 4 : at + 4 + n].decode("utf-8", "replace")
    except (OSError, IndexError):
        return ""


def sniff(path: str | Path) -> str:
    """The kind of ``path`` (a key of :data:`KINDS`), from its content, not its name."""
    p = Path(path)
    if p.is_dir():
        return "folder"
    try:
        with open(p, "rb") as f:
            head = f.read(8)
    except FileNotFoundError:
        return "missing"
    if head == MCAP_MAGIC:
        return "foxglove" if _mcap_library(p).startswith("foxglove-sdk") else "mcap"
    if head.startswith(b"PK\x03\x04"):
        return _npz_kind(p)
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        return "binary"
    try:
        doc = json.loads(text)
    except ValueError:
        doc = None
    else:
        if isinstance(doc, dict) and doc.get("format") == "terresoro-primitives":
            return "primitives"
        return "json"
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return "text"
    if isinstance(doc.get("gait"), list) or isinstance(doc.get("library"), list):
        return "library"
    return "toml"


def describe(kind: str) -> str:
    """What a file of ``kind`` is and, where one does, which command takes it."""
    what, takes = KINDS[kind]
    return f"{what}; {takes}" if takes else what


def expect(path: str | Path, kinds: Iterable[str], flag: str, wants: str) -> str:
    """Refuse ``path`` unless it is of one of ``kinds`` (raises FileKindError naming
    ``flag``, what the file is, what the flag takes (``wants``) and which command takes
    the file); its kind."""
    kind = sniff(path)
    if kind not in set(kinds):
        if kind == "missing":
            raise FileKindError(f"{flag} {path}: no such file (it takes {wants})")
        raise FileKindError(f"{flag} {path} is {describe(kind)}; {flag} takes {wants}")
    return kind
