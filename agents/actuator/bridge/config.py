"""The settings of a bridge."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BridgeConfig"]


@dataclass
class BridgeConfig:
    """Settings of a bridge (the ``[actuator]`` section plus the command line)."""

    port: str
    dialect: str = "legacy"
    baud: int = 9600
    reply_timeout: float = 8.0  # s to wait for a reply (and between progress lines)
    reconnect_interval: float = 1.0  # s, first back-off when the port is missing
    reconnect_max: float = 10.0  # s, longest back-off
    heartbeat_interval: float = 0.5  # s between v1 heartbeats
    heartbeat_timeout: float = 2.0  # s without a heartbeat before the v1 board relaxes
    unspool_duration: float = 0.05  # s of reverse drive when a limb relaxes (v1)
    state_duration: float = 0.45  # s per state when a command does not say
    chunk_cycles: int = 1  # legacy: cycles per `start` (the stop granularity)
    banner_wait: float = 2.0  # legacy: s to wait for a boot banner after opening
    hello_retry: float = 0.5  # v1: s between hello attempts while connecting
    # s without a supervisor heartbeat (Bridge.heartbeat) before the robot is stopped;
    # armed by the first heartbeat, 0 = off
    watchdog: float = 1.0
    # accept commands whose ``source`` is one of these only (empty = from anyone)
    command_sources: tuple[str, ...] = ()
    # the robot description's limb count (states 1..2^N) and name: a v1 board must say the
    # same count in its hello reply; the legacy firmware has four limbs
    limbs: int = 4
    robot: str = "terresoro4"

    def __post_init__(self) -> None:
        if self.dialect not in ("legacy", "v1"):
            raise ValueError(f"actuator dialect {self.dialect!r} is not 'legacy' or 'v1'")
        if not self.port:
            raise ValueError("actuator port is empty: pass --port (e.g. /dev/ttyACM0)")
        if self.baud <= 0:
            raise ValueError(f"actuator baud {self.baud} must be > 0")
        if self.chunk_cycles < 1:
            raise ValueError(f"actuator chunk_cycles {self.chunk_cycles} must be >= 1")
        if self.reply_timeout <= 0:
            raise ValueError("actuator reply_timeout must be > 0 s")
        if isinstance(self.limbs, bool) or not isinstance(self.limbs, int) or self.limbs < 1:
            raise ValueError(f"actuator limbs {self.limbs!r} must be a positive integer")
        if self.dialect == "legacy" and self.limbs != 4:
            raise ValueError(
                f"actuator dialect 'legacy' is the published four-limb sketch; robot "
                f"{self.robot} has {self.limbs} limbs: use --dialect v1"
            )
        if self.watchdog < 0:
            raise ValueError(f"actuator watchdog {self.watchdog} must be >= 0 s (0 = off)")
