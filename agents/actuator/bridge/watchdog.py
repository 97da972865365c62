"""The bridge's watchdog over the supervisor.

The agent calls :meth:`Watchdog.beat` on every supervisor status (published at a steady
rate). Once a beat has been seen, ``timeout`` s without one while the robot has work trip
it once, until the next beat: a supervisor cut off by the network cannot leave the robot
running out the cycles it handed over, whatever the bus's liveliness lease.
"""

from __future__ import annotations

import time

__all__ = ["Watchdog"]


class Watchdog:
    """Armed by the first beat; ``timeout`` 0 turns it off."""

    def __init__(self, timeout: float):
        self.timeout = timeout
        self.beat_at: float | None = None  # last beat; None = unarmed
        self.tripped = False
        self.trips = 0

    @property
    def armed(self) -> bool:
        return self.beat_at is not None

    def beat(self) -> None:
        """The supervisor is alive: arm and feed the watchdog."""
        self.beat_at = time.monotonic()
        self.tripped = False

    def disarm(self) -> None:
        """Forget the supervisor (it left)."""
        self.beat_at = None
        self.tripped = False

    def check(self, now: float, busy: bool) -> float | None:
        """The seconds of silence when the watchdog trips now (the robot is ``busy``, i.e.
        has a command running or queued), else None."""
        beat = self.beat_at
        if (
            beat is None
            or self.tripped
            or not self.timeout
            or now - beat <= self.timeout
            or not busy
        ):
            return None
        self.tripped = True
        self.trips += 1
        return now - beat
