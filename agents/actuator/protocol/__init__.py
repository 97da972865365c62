"""Serial protocol dialects of the robot's board: pure encoders and decoders, no I/O.

Two dialects (see ``docs/firmware-protocol.md``):

- ``legacy``: the published TerreSoRo firmware, byte for byte (9600 baud, words ended by a
  space, ``define <slot> <states...> end ``, ``start <slot> <cycles> ``; replies
  ``#Defined``, ``State N: bbbb`` at a state's begin and its ``\\r\\n`` at its end,
  ``#Completed Cycle <slot> <n> times``, and the boot banner of 16 ``State m = bbbb \\r\\n``
  lines). Slots are the letters ``A``..``J`` only.
- ``v1``: the project's own line protocol, ``<id> <verb> [args...]*HH\\n`` where ``HH`` is the
  XOR of every byte before ``*`` in two upper-case hex digits; replies ``ack``/``nack`` with
  reason, one ``st`` line per limb-state change (command id, completed cycles, state,
  millis), ``cyc`` per completed cycle, ``done``, ``stopped`` and the ``hello`` banner.

Robot states are the paper's numbers 1..16 (state m is m-1 in binary, limb 1 the most
significant bit), as in ``common.gaits``; a v1 board of N limbs (its hello reply says N when
it is not four) takes 1..2^N. Decoders never raise on input bytes: anything
they do not understand becomes a :class:`Garbage` item, which the bridge counts.

The dialects live in :mod:`.legacy` and :mod:`.v1`, what they share in :mod:`.shared` and
the board's slots in :mod:`.slots`. Every name is also here: the bridge, the emulator and
the tests use the package as one namespace (``from agents.actuator import protocol as P``).
"""

from agents.actuator.protocol.legacy import (
    LEGACY_RX_BUFFER,
    LEGACY_SLOTS,
    Banner,
    Completed,
    Defined,
    Index,
    LegacyDecoder,
    StateBegin,
    StateEnd,
    Value,
    legacy_banner,
    legacy_completed,
    legacy_define,
    legacy_define_reply,
    legacy_start,
    legacy_state_begin,
)
from agents.actuator.protocol.shared import (
    DEFAULT_LIMBS,
    MAX_LIMBS,
    Garbage,
    ProtocolError,
    bits_of,
    check_limbs,
    max_state,
)
from agents.actuator.protocol.slots import SlotMap
from agents.actuator.protocol.v1 import (
    BOARD_VERBS,
    HOST_VERBS,
    NACK_REASONS,
    V1_MAX_ID,
    V1_MAX_LINE,
    V1_MAX_STATES,
    V1_SLOTS,
    V1_VERSION,
    V1Command,
    V1Decoder,
    V1Reply,
    checksum,
    decode_v1_command,
    decode_v1_reply,
    encode_v1_command,
    encode_v1_reply,
    hello_ack_args,
    hello_limbs,
    v1_frame,
    v1_line_id,
    v1_unframe,
)

__all__ = [
    "ProtocolError",
    "bits_of",
    "DEFAULT_LIMBS",
    "MAX_LIMBS",
    "check_limbs",
    "max_state",
    "hello_ack_args",
    "hello_limbs",
    "LEGACY_SLOTS",
    "LEGACY_RX_BUFFER",
    "legacy_define",
    "legacy_start",
    "legacy_banner",
    "legacy_define_reply",
    "legacy_state_begin",
    "legacy_completed",
    "LegacyDecoder",
    "Banner",
    "StateBegin",
    "StateEnd",
    "Index",
    "Value",
    "Defined",
    "Completed",
    "Garbage",
    "V1_VERSION",
    "V1_MAX_LINE",
    "V1_SLOTS",
    "V1_MAX_STATES",
    "V1_MAX_ID",
    "NACK_REASONS",
    "HOST_VERBS",
    "BOARD_VERBS",
    "checksum",
    "v1_frame",
    "v1_unframe",
    "V1Command",
    "V1Reply",
    "encode_v1_command",
    "decode_v1_command",
    "encode_v1_reply",
    "decode_v1_reply",
    "V1Decoder",
    "v1_line_id",
    "SlotMap",
]
