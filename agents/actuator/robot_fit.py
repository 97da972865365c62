"""What the robot description (``[robot] kind``, ``--robot-kind``) asks of the board: its
limb count and a dialect the robot's firmware speaks.

The description lists its dialects (``common/robot.py``): ``terresoro4`` speaks ``legacy``
(the published four-limb sketch) and ``v1``, ``terresoro3`` only ``v1``. Without a dialect
given (``--dialect``, or ``[actuator] dialect``, whose default ``""`` means "the robot's"),
the bridge and the emulator take ``legacy`` when the robot speaks it (today's default,
unchanged) and else the robot's first (``actuator --robot-kind terresoro3``: v1); a dialect
the robot does not speak is refused with the reason, also when given explicitly
(``--dialect legacy`` for three limbs).
"""

from __future__ import annotations

__all__ = ["default_dialect", "check_dialect"]


def default_dialect(robot) -> str:
    """``legacy`` when the robot speaks it, else the first dialect of its description."""
    return "legacy" if "legacy" in robot.dialects else robot.dialects[0]


def check_dialect(robot, dialect: str | None, where: str = "--dialect") -> str:
    """``dialect`` (None: :func:`default_dialect`), refused with a ValueError naming
    ``where`` when the robot's firmware does not speak it."""
    if dialect is None:
        return default_dialect(robot)
    if dialect not in robot.dialects:
        why = (
            f"legacy is the published four-limb sketch and robot {robot.name} has "
            f"{robot.limbs} limbs"
            if dialect == "legacy" and robot.limbs != 4
            else f"robot {robot.name}'s description lists {', '.join(robot.dialects)}"
        )
        raise ValueError(
            f"{where} {dialect}: {why}; use {' or '.join(f'--dialect {d}' for d in robot.dialects)}"
        )
    return dialect
