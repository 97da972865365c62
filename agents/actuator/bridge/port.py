"""Opening the bridge's serial port: anything ``serial.serial_for_url`` opens (a device, a
pty path, ``socket://host:port``). A missing port is retried with a doubling back-off
(``reconnect_interval`` up to ``reconnect_max``), each failure reported as a fault: the
first as an error, the rest as warnings until the port opens again."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import serial

from agents.actuator.bridge.config import BridgeConfig

__all__ = ["PortOpener"]


class PortOpener:
    """Opens ``cfg.port``; ``on_fault(kind, message, level, **data)`` hears of failures."""

    def __init__(self, cfg: BridgeConfig, closed: threading.Event, on_fault: Callable[..., None]):
        self.cfg = cfg
        self._closed = closed
        self._on_fault = on_fault
        self._backoff = cfg.reconnect_interval
        self._retry_at = 0.0
        self._missing_reported = False

    def open(self) -> serial.SerialBase | None:
        """The open port, or None (not yet time to retry, or it failed: retry later)."""
        now = time.monotonic()
        if now < self._retry_at:
            self._closed.wait(min(0.05, self._retry_at - now))
            return None
        try:
            ser = serial.serial_for_url(
                self.cfg.port, baudrate=self.cfg.baud, timeout=0.01, write_timeout=2.0
            )
        except (serial.SerialException, OSError, ValueError) as e:
            self._on_fault(
                "serial_fault",
                f"cannot open {self.cfg.port}: {e}; retrying in {self._backoff:.1f} s",
                level="warning" if self._missing_reported else "error",
                port=self.cfg.port,
                retry_in=self._backoff,
            )
            self._missing_reported = True
            self._retry_at = time.monotonic() + self._backoff
            self._backoff = min(self._backoff * 2, self.cfg.reconnect_max)
            return None
        self._backoff = self.cfg.reconnect_interval
        self._missing_reported = False
        return ser

    def retry_later(self) -> None:
        """The port was lost: wait the current back-off before opening it again."""
        self._retry_at = time.monotonic() + self._backoff
