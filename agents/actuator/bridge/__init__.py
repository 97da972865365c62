"""The serial bridge: gait commands in, board bytes out, gait statuses back. No Zenoh.

:class:`Bridge` owns one serial port (anything ``serial.serial_for_url`` opens: a device,
a pty path, ``socket://host:port``) on one worker thread, speaks the ``legacy`` or ``v1``
dialect of :mod:`agents.actuator.protocol`, and reports through two callbacks:
``on_status(GaitStatus)`` and ``on_event(Event)``.

For every command it reports ``accepted``, one ``state`` per limb-state change, one
``cycle`` per completed cycle, and a final ``done``, ``error`` or ``stopped`` (``done`` is
true on that final one). Gaits are defined on the board once and again after a reset or a
reconnect. Faults never end the worker: a missing port is retried with back-off, a lost
port is reported and reopened (the interrupted command is not resumed), a board reset
(legacy banner, v1 ``hello``) fails the running command, garbage is counted, and no reply
within ``reply_timeout`` fails the command.

Limbs: the robot description's limb count N (``BridgeConfig.limbs``) bounds the states a
command may hold (1..2^N, refused before anything is sent); a v1 board says its own count
in its ``hello`` reply (none: four), and on a board of another count the bridge drives
nothing and reports ``limb_mismatch``. The legacy firmware has four limbs.

Stopping: v1 sends ``stop`` at once from the caller's thread (the board relaxes all limbs
mid-cycle); the legacy firmware cannot interrupt a ``start``, so the bridge sends each
command in chunks of ``chunk_cycles`` cycles and sends the next chunk only when the board
reports the running one complete (never more than one chunk on the board), so a stop takes
effect after the running chunk (the status and a ``stop_deferred`` event say so).

Watchdog: the agent calls :meth:`Bridge.heartbeat` on every supervisor status (published at
a steady rate). Once a heartbeat has been seen, ``watchdog`` s without one stop the robot as
above (a ``watchdog`` event says so): a supervisor cut off by the network cannot leave the
robot running out the cycles it handed over, whatever the bus's liveliness lease.

Modules: :mod:`.serial_bridge` (the :class:`Bridge`, its worker and a command's way),
:mod:`.v1_dialect` and :mod:`.legacy_dialect` (each dialect's handshake and replies),
:mod:`.job` (a command and its chunks), :mod:`.watchdog`, :mod:`.port` (opening the port,
with back-off), :mod:`.reporting` (statuses and events), :mod:`.config`.
"""

from agents.actuator.bridge.config import BridgeConfig
from agents.actuator.bridge.serial_bridge import Bridge

__all__ = ["BridgeConfig", "Bridge"]
