"""Finding a data file by path or by the name of a file the project ships."""

from __future__ import annotations

from pathlib import Path

__all__ = ["resolve"]


def resolve(
    name_or_path: str | Path, folder: Path, suffix: str, what: str, error: type[Exception]
) -> Path:
    """The file ``name_or_path`` names: a path, or ``folder/<name><suffix>`` for a bare name.

    Raises ``error`` naming what was looked for and listing the shipped names.
    """
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        p = folder / f"{name_or_path}{suffix}"
    if not p.is_file():
        shipped = sorted(x.stem for x in folder.glob(f"*{suffix}"))
        raise error(
            f"{what} {str(name_or_path)!r} not found (looked for {p}); "
            f"shipped: {', '.join(shipped) or 'none'}"
        )
    return p
