"""A Python emulator of the robot's board, in both dialects, with a time-scale factor.

:class:`Board` runs one firmware program on its own thread against a virtual clock
(``millis()`` runs ``speed`` times faster than the wall clock) and talks bytes:
``receive(data)`` is what the host sent, the ``write`` callback gets what the board sends.
Every limb-state change is reported to ``on_limbs(state, millis)`` (state 1..2^N), which is
how the simulator's robot body follows the board. A board has ``limbs`` limbs (4 unless
told: a v1 board of three limbs emulates ``terresoro.ino`` built with
``-DTERRESORO_LIMBS=3``; the legacy sketch has four).

- ``legacy`` emulates the published sketch: the 16-line boot banner, the 5 s start-up delay,
  words ended by a space or by 1 s of silence, ``define``/``start`` replies, 450 ms per state
  of which 50 ms unspool, a 63-byte receive buffer that nothing reads during the boot delay
  or while a ``start`` runs (further bytes are lost), no interruption, no stop.
- ``v1`` emulates ``firmware/terresoro/terresoro.ino`` through :class:`V1Firmware`, a
  line-for-line model of the sketch's non-blocking loop. Its heartbeat watchdog counts wall
  time at any ``speed`` (a real board's ``millis()`` at 1x; the gait's timing is the fast
  clock's), so a host's ``heartbeat_timeout`` is wall seconds whatever the speed-up.

Output is paced at the serial baud rate (scaled by ``speed``). Faults for tests: drop or
corrupt the next output bytes, go silent, reset. Transports: :class:`PtyServer` (a pty
whose path pyserial opens) and :class:`TcpServer` (``socket://127.0.0.1:PORT``).

Modules: :mod:`.board` (the board: clock, serial port, faults, limbs), :mod:`.legacy_sketch`
and :mod:`.v1_sketch` (the programs it runs), :mod:`.servers` (the transports).

No Zenoh in here; ``agents/actuator/cli.py`` adds the bus for ``--publish-limbs``.
"""

from agents.actuator.emulator.board import Board, BoardReset
from agents.actuator.emulator.servers import PtyServer, TcpServer
from agents.actuator.emulator.v1_sketch import V1Firmware

__all__ = ["Board", "V1Firmware", "PtyServer", "TcpServer", "BoardReset"]
