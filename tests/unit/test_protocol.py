"""The serial protocol dialects: byte-exact legacy encoding, v1 round trips, fuzzed input."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.actuator import protocol as P

states_st = st.lists(st.integers(1, 16), min_size=1, max_size=P.V1_MAX_STATES)


def test_legacy_commands_are_the_published_bytes():
    assert P.legacy_define("G", [3, 15, 1]) == b"define G 3 15 1 end "
    assert P.legacy_start("G", 12) == b"start G 12 "
    banner = P.legacy_banner().split(b"\r\n")
    assert banner[0] == b"State 1 = 0000 " and banner[2] == b"State 3 = 0010 "
    assert banner[15] == b"State 16 = 1111 " and len(banner) == 17 and banner[16] == b""
    assert P.legacy_define_reply("G", [3, 15, 1]) == (
        b"The index is 6\r\n3\r\n15\r\n1\r\n#Defined\r\n"
    )
    assert P.legacy_state_begin(15) == b"State 15: 1110"
    assert P.legacy_completed("G", 12) == b"#Completed Cycle G 12 times\r\n"


@pytest.mark.parametrize("slot", ["K", "a", "", "AB", 1])
def test_legacy_rejects_slots_outside_a_to_j(slot):
    with pytest.raises(P.ProtocolError, match="A..J"):
        P.legacy_define(slot, [1])


def test_legacy_rejects_bad_states_and_counts():
    with pytest.raises(P.ProtocolError, match="1..16"):
        P.legacy_define("A", [0])
    with pytest.raises(P.ProtocolError, match="0..32767"):
        P.legacy_start("A", 40000)


def test_legacy_decoder_reports_state_begin_before_its_line_ends():
    d = P.LegacyDecoder()
    assert d.feed(b"State 3: 00") == []
    assert d.feed(b"10") == [P.StateBegin(3, "0010")]
    assert d.feed(b"\r\n#Completed Cycle G 1 times\r\n") == [P.StateEnd(), P.Completed("G", 1)]


def test_legacy_decoder_reads_banner_and_define_reply():
    d = P.LegacyDecoder()
    items = d.feed(P.legacy_banner() + P.legacy_define_reply("B", [16, 7, 5, 11, 14]))
    assert items[:16] == [P.Banner(m) for m in range(1, 17)]
    assert items[16:] == [P.Index(1), *(P.Value(v) for v in (16, 7, 5, 11, 14)), P.Defined()]
    assert d.garbage == 0


def test_legacy_decoder_counts_garbage_and_resynchronises():
    d = P.LegacyDecoder()
    items = d.feed(b"xx\x00State 5: 0100\r\nSta\r\nState 9: 1111\r\n")
    assert P.StateBegin(5, "0100") in items
    assert d.garbage == 3  # the noise, the truncated line, the state whose bits lie
    assert not any(isinstance(i, P.StateBegin) and i.state == 9 for i in items)


@settings(max_examples=200, deadline=None)
@given(slot=st.sampled_from(P.LEGACY_SLOTS), states=states_st, cuts=st.lists(st.integers(1, 8)))
def test_legacy_stream_decodes_the_same_whatever_the_chunking(slot, states, cuts):
    stream = P.legacy_define_reply(slot, states)
    for s in states:
        stream += P.legacy_state_begin(s) + b"\r\n"
    stream += P.legacy_completed(slot, 1)
    whole = P.LegacyDecoder().feed(stream)
    d, parts, i = P.LegacyDecoder(), [], 0
    for c in cuts:
        parts += d.feed(stream[i : i + c])
        i += c
    parts += d.feed(stream[i:])
    assert parts == whole
    assert whole[0] == P.Index(P.LEGACY_SLOTS.index(slot))
    assert [x.state for x in whole if isinstance(x, P.StateBegin)] == states
    assert whole[-1] == P.Completed(slot, 1)


command_st = st.one_of(
    st.builds(P.V1Command, st.integers(0, P.V1_MAX_ID), st.sampled_from(["hello", "hb", "stop"])),
    st.builds(
        lambda i, slot, states: P.V1Command(i, "def", (slot, *states)),
        st.integers(0, P.V1_MAX_ID),
        st.integers(0, P.V1_SLOTS - 1),
        st.lists(st.integers(1, 16), min_size=1, max_size=15),
    ),
    st.builds(
        lambda i, slot, n, t: P.V1Command(i, "run", (slot, n) if t is None else (slot, n, t)),
        st.integers(0, P.V1_MAX_ID),
        st.integers(0, P.V1_SLOTS - 1),
        st.integers(0, 65535),
        st.none() | st.integers(10, 60000),
    ),
    st.builds(
        lambda i, t, u, h: P.V1Command(i, "cfg", (t, min(u, t), h)),
        st.integers(0, P.V1_MAX_ID),
        st.integers(10, 60000),
        st.integers(0, 60000),
        st.integers(100, 60000),
    ),
)


@settings(max_examples=300, deadline=None)
@given(cmd=command_st)
def test_v1_commands_round_trip(cmd):
    line = P.encode_v1_command(cmd)
    assert line.endswith(b"\n") and len(line) <= P.V1_MAX_LINE
    assert P.decode_v1_command(line[:-1]) == cmd


reply_st = st.one_of(
    st.builds(
        lambda v, ms: P.V1Reply("hello", 0, (v, ms), "terresoro"),
        st.integers(0, 99),
        st.integers(0, 2**31),
    ),
    st.builds(
        lambda i, a: P.V1Reply("ack", i, tuple(a)),
        st.integers(0, P.V1_MAX_ID),
        st.lists(st.integers(0, 999), max_size=3),
    ),
    st.builds(
        lambda i, r: P.V1Reply("nack", i, (), r),
        st.integers(0, 999),
        st.sampled_from(P.NACK_REASONS),
    ),
    st.builds(
        lambda i, c, s, ms: P.V1Reply("st", i, (c, s, ms)),
        st.integers(0, P.V1_MAX_ID),
        st.integers(0, 65535),
        st.integers(1, 16),
        st.integers(0, 2**32 - 1),
    ),
    st.builds(
        lambda verb, i, c, ms: P.V1Reply(verb, i, (c, ms)),
        st.sampled_from(["cyc", "done"]),
        st.integers(0, P.V1_MAX_ID),
        st.integers(0, 65535),
        st.integers(0, 2**32 - 1),
    ),
    st.builds(
        lambda i, why, c, ms: P.V1Reply("stopped", i, (c, ms), why),
        st.integers(0, P.V1_MAX_ID),
        st.sampled_from(["stop", "heartbeat"]),
        st.integers(0, 65535),
        st.integers(0, 2**32 - 1),
    ),
)


@settings(max_examples=300, deadline=None)
@given(replies=st.lists(reply_st, max_size=6), cuts=st.lists(st.integers(1, 30), max_size=8))
def test_v1_replies_round_trip_through_the_stream_decoder(replies, cuts):
    stream = b"".join(P.encode_v1_reply(r) for r in replies)
    d, out, i = P.V1Decoder(), [], 0
    for c in cuts:
        out += d.feed(stream[i : i + c])
        i += c
    out += d.feed(stream[i:])
    assert out == replies
    assert d.garbage == 0


def test_v1_checksum_guards_every_byte():
    line = P.encode_v1_command(P.V1Command(7, "run", (2, 3)))[:-1]
    assert line == b"7 run 2 3*" + b"%02X" % P.checksum(b"7 run 2 3")
    for i in range(len(line) - 3):
        bad = bytearray(line)
        bad[i] ^= 0x01
        assert isinstance(P.decode_v1_command(bytes(bad)), str)


@pytest.mark.parametrize(
    "body, reason",
    [
        ("1 fly", "verb"),
        ("1 run 0", "args"),
        ("1 run 9 1", "range"),
        ("1 def 0 17", "range"),
        ("x hello", "syntax"),
        ("1 run 0 1 5", "range"),
        ("1 cfg 450 500 1000", "range"),
    ],
)
def test_v1_decoder_names_the_reason(body, reason):
    assert P.decode_v1_command(P.v1_frame(body)[:-1]) == reason


def test_v1_encoder_refuses_out_of_range():
    with pytest.raises(P.ProtocolError, match="slot"):
        P.encode_v1_command(P.V1Command(1, "def", (8, 1)))
    with pytest.raises(P.ProtocolError, match="verb"):
        P.encode_v1_command(P.V1Command(1, "jump"))


@settings(max_examples=500, deadline=None)
@given(data=st.binary(max_size=300))
def test_fuzzed_bytes_never_raise_out_of_the_decoders(data):
    for d in (P.LegacyDecoder(), P.V1Decoder()):
        items = d.feed(data)
        items += d.feed(data[::-1])
        assert all(
            isinstance(
                i,
                (
                    P.Garbage,
                    P.V1Reply,
                    P.Banner,
                    P.StateBegin,
                    P.StateEnd,
                    P.Index,
                    P.Value,
                    P.Defined,
                    P.Completed,
                ),
            )
            for i in items
        )
    assert isinstance(P.decode_v1_command(data), (P.V1Command, str))
    assert isinstance(P.decode_v1_reply(data), (P.V1Reply, P.Garbage))


@settings(max_examples=300, deadline=None)
@given(body=st.text(alphabet="0123456789 -abcdefghijklmnopqrstuvwxyz", max_size=40))
def test_fuzzed_well_framed_lines_never_raise(body):
    framed = P.v1_frame(body)[:-1]
    assert isinstance(P.decode_v1_command(framed), (P.V1Command, str))
    assert isinstance(P.decode_v1_reply(framed), (P.V1Reply, P.Garbage))


def test_slot_map_keeps_letter_names_and_maps_others_to_free_slots():
    m = P.SlotMap(P.LEGACY_SLOTS)
    assert m.lookup("G", [3, 15, 1]) == ("G", False)
    m.mark_defined("G")
    assert m.lookup("G", [3, 15, 1]) == ("G", True)
    k, defined = m.lookup("K", [5, 14, 1])
    assert k in P.LEGACY_SLOTS and k != "G" and not defined
    # A gait redefined with other states keeps its slot but must be defined again.
    assert m.lookup("G", [3, 15, 2]) == ("G", False)
    m.mark_defined(k)
    m.forget()
    assert m.lookup("K", [5, 14, 1]) == (k, False)


def test_slot_map_reuses_the_least_recently_used_slot_when_full():
    m = P.SlotMap(P.LEGACY_SLOTS)
    names = [f"g{i}" for i in range(10)]
    slots = [m.lookup(n, [1])[0] for n in names]
    assert sorted(slots) == sorted(P.LEGACY_SLOTS)
    m.lookup("g0", [1])  # g1 is now the least recently used
    assert m.lookup("new", [2])[0] == slots[1]
