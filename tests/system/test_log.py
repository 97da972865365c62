"""``log info``, ``log cat`` and ``log recover``, including bad input."""

from __future__ import annotations

import json
import struct
import subprocess

import msgpack
import pytest
from support import ROOT, terresoro_cmd

from agents.recorder.inspect_log import cat_lines, log_info
from agents.recorder.log_reader import LogError, check_log, read_messages
from agents.recorder.log_writer import MCAP_MAGIC, LogWriter
from agents.recorder.recorder import Recorder, RecorderSettings
from agents.recorder.recover import recover
from common.messages import GaitStatus, Pose


def _cli(*args):
    return subprocess.run(
        terresoro_cmd(*args), cwd=ROOT, capture_output=True, text=True, timeout=60
    )


@pytest.fixture
def small_log(tmp_path):
    """A cleanly closed log: 200 poses at 100 Hz with one seq gap, 3 gait statuses."""
    rec = Recorder(RecorderSettings(output=str(tmp_path / "small.mcap")))
    rec.start()
    t = 1_750_000_000.0
    for i in range(201):
        if i == 50:
            continue  # a message the bus lost
        rec.handle(
            "terresoro/r1/pose",
            Pose(x=i, y=0, theta=0, stamp=t + i / 100, seq=i).encode(),
            t + i / 100,
        )
    for c in range(3):
        s = GaitStatus(gait="T1", cycle=c, state=5, done=c == 2, stamp=t + c, seq=c)
        rec.handle("terresoro/r1/gait/status", s.encode(), t + c)
    rec.handle("terresoro/r1/custom", b"\xc1", t + 1.0)  # not msgpack: kept, shown with error
    (path,) = rec.stop()
    return path


def test_info_counts_channels_rates_duration_drops(small_log):
    info = log_info(small_log)
    assert info.messages == 204
    assert info.duration == pytest.approx(2.0, abs=1e-6)
    ch = {c.key: c for c in info.channels}
    assert ch["terresoro/r1/pose"].messages == 200
    assert ch["terresoro/r1/pose"].rate == pytest.approx(100.0)
    assert ch["terresoro/r1/pose"].seq_gaps == 1 and info.seq_gaps == 1
    assert ch["terresoro/r1/gait/status"].schema == "terresoro.GaitStatus"
    assert ch["terresoro/r1/custom"].schema == ""
    assert info.recorder["seq_gaps"] == "1"
    p = _cli("log", "info", str(small_log))
    assert p.returncode == 0, p.stderr
    assert "messages:  204" in p.stdout and "terresoro/r1/pose" in p.stdout
    assert "1 seq gaps seen while recording" in p.stdout
    assert "duration:  2.000 s" in p.stdout
    j = json.loads(_cli("log", "info", str(small_log), "--json").stdout)
    assert j["size"] == small_log.stat().st_size and j["messages"] == 204


def test_cat_prints_decoded_json_lines(small_log):
    lines = [json.loads(x) for x in cat_lines(small_log, ["gait/status"])]
    assert [x["cycle"] for x in lines] == [0, 1, 2]
    assert lines[0]["key"] == "terresoro/r1/gait/status" and lines[2]["done"] is True
    p = _cli("log", "cat", str(small_log), "--topics", "terresoro/*/pose", "custom")
    rows = [json.loads(x) for x in p.stdout.splitlines()]
    assert len(rows) == 201
    poses = [r for r in rows if r["key"].endswith("pose")]
    assert [r["x"] for r in poses][:3] == [0.0, 1.0, 2.0]
    (bad,) = [r for r in rows if r["key"].endswith("custom")]
    assert "not valid msgpack" in bad["error"] and bad["size"] == 1


def test_bad_input_gives_clear_errors(tmp_path, small_log):
    text = tmp_path / "notes.mcap"
    text.write_text("hello, this is not a log\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    # Truncated inside the first chunk's header: magic, header record, then 5 bytes of a
    # chunk record's opcode and length.
    data = small_log.read_bytes()
    first_chunk = data.index(b"\x06", len(MCAP_MAGIC) + 9)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: first_chunk + 5])
    cases = [
        (text, "not an MCAP file"),
        (empty, "empty"),
        (cut, "incomplete"),
        (tmp_path / "missing.mcap", "no such file"),
    ]
    commands = [("log", "info"), ("log", "cat"), ("replay",), ("plot",)]
    for (path, words), cmd in zip(cases, commands, strict=True):
        with pytest.raises(LogError, match=words):
            check_log(path)
        # One command per case shows the CLI wiring; every command shares check_log.
        p = _cli(*cmd, str(path), "--connect", "tcp/127.0.0.1:9")
        assert p.returncode == 2, (cmd, path, p.stdout, p.stderr)
        assert words in p.stderr and "Traceback" not in p.stderr, p.stderr
    # recover: clear errors for what is not MCAP at all, a result for the cut one
    for path, words in cases[:2]:
        with pytest.raises(LogError, match=words):
            recover(path)
    p = _cli("log", "recover", str(text))
    assert p.returncode == 2 and "not an MCAP file" in p.stderr
    report = recover(cut)
    assert report.messages == 0 and "EndOfFile" in report.stopped_by
    check_log(report.output)


def _chunk_offsets(data: bytes) -> list[int]:
    """Offsets of the chunk records, walking the records from the start."""
    out, pos = [], len(MCAP_MAGIC)
    while pos + 9 <= len(data) - len(MCAP_MAGIC):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        if data[pos] == 0x06:
            out.append(pos)
        pos += 9 + length
    return out


def test_recover_cut_in_chunk_header_and_mid_chunk(tmp_path):
    log = LogWriter(tmp_path / "run.mcap", chunk_size=2000)
    for i in range(500):
        log.write("terresoro/r1/pose", Pose(x=i, y=0, theta=0, seq=i).encode(), 1e9 + i)
    log.close()
    data = (tmp_path / "run.mcap").read_bytes()
    chunks = _chunk_offsets(data)
    assert len(chunks) > 5
    for name, cut_at in (("header", chunks[3] + 12), ("middle", chunks[3] + 200)):
        cut = tmp_path / f"cut_{name}.mcap"
        cut.write_bytes(data[:cut_at])
        report = recover(cut)
        seqs = [msgpack.unpackb(m.payload)["seq"] for m in read_messages(report.output)]
        # Every message of the three complete chunks before the cut, in order, nothing else.
        assert seqs == list(range(len(seqs))) and report.chunks == 3 and seqs
        assert report.messages == len(seqs)
    full = recover(tmp_path / "run.mcap", tmp_path / "copy.mcap")
    assert full.complete and full.messages == 500


def test_recover_drops_a_corrupt_chunk_and_keeps_the_rest(tmp_path):
    log = LogWriter(tmp_path / "run.mcap", chunk_size=2000)
    for i in range(300):
        log.write("terresoro/r1/pose", Pose(x=i, y=0, theta=0, seq=i).encode(), 1e9 + i)
    log.flush()
    data = bytearray((tmp_path / "run.mcap").read_bytes())
    log.close()
    third = _chunk_offsets(bytes(data))[2]  # (the first holds the channel definitions)
    # Flip bytes inside the third chunk's compressed records: its CRC no longer matches.
    data[third + 120 : third + 124] = b"\x00\x11\x22\x33"
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    report = recover(bad)
    assert report.bad_chunks == 1 and report.chunks == len(_chunk_offsets(bytes(data))) - 1
    seqs = [msgpack.unpackb(m.payload)["seq"] for m in read_messages(report.output)]
    assert report.messages == len(seqs) and 0 in seqs and 299 in seqs
    assert len(seqs) < 300 and seqs == sorted(seqs)
