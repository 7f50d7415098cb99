"""The emulator's Protocol 2.0 codec, checked against the e-manual's packets and the SDK's own codec."""

from __future__ import annotations

import random

import pytest
from dynamixel_sdk import PacketHandler
from hypothesis import given, settings
from hypothesis import strategies as st

from fetchd.hil import dynamixel_protocol as proto

# from the ROBOTIS Protocol 2.0 e-manual: PING id 1, and READ id 1 of 4 bytes at 132
PING_1 = bytes.fromhex("FFFFFD0001030001194E")
READ_1 = bytes.fromhex("FFFFFD0001070002840004001D15")


def test_encode_matches_the_manual():
    assert proto.encode(1, proto.INST_PING) == PING_1
    assert proto.encode(1, proto.INST_READ, bytes([0x84, 0x00, 0x04, 0x00])) == READ_1


def test_crc_matches_the_sdk():
    sdk = PacketHandler(2.0)
    rng = random.Random(3)
    for _ in range(50):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80)))
        assert proto.crc16(data) == sdk.updateCRC(0, list(data), len(data))


@given(st.binary(max_size=64))
@settings(max_examples=200, deadline=None)
def test_stuffing_round_trips_and_hides_the_header(payload):
    stuffed = proto.stuff(payload)
    assert proto.unstuff(stuffed) == payload
    framed = proto.encode(3, proto.INST_WRITE, payload)
    assert framed.count(b"\xff\xff\xfd\x00") == 1


def test_stuffing_follows_the_manual():
    assert proto.stuff(bytes.fromhex("FFFFFD01")) == bytes.fromhex("FFFFFDFD01")


@given(st.lists(st.tuples(st.integers(0, 252), st.binary(max_size=30)), max_size=5),
       st.binary(max_size=40))
@settings(max_examples=150, deadline=None)
def test_parser_finds_every_packet_through_noise_in_any_chunking(packets, noise):
    noise = noise.replace(b"\xff\xff\xfd", b"\xff\xfe\xfd")   # noise that is not itself a header
    stream = noise + b"".join(proto.encode(i, proto.INST_WRITE, p) for i, p in packets)
    parser = proto.StreamParser()
    got = []
    rng = random.Random(len(stream))
    k = 0
    while k < len(stream):
        n = rng.randrange(1, 9)
        got += parser.feed(stream[k:k + n])
        k += n
    assert [(p.servo_id, p.params) for p in got if p.crc_ok] == [(i, p) for i, p in packets]


def test_parser_flags_a_bad_crc_and_drops_garbage_without_raising():
    parser = proto.StreamParser()
    bad = bytearray(PING_1)
    bad[-1] ^= 0xFF
    out = parser.feed(b"\x00\x13\xff" + bytes(bad) + PING_1)
    assert [p.crc_ok for p in out] == [False, True]
    assert parser.crc_errors == 1 and parser.dropped_bytes == 3


def test_parser_skips_an_impossible_length_and_resynchronises():
    parser = proto.StreamParser()
    junk = b"\xff\xff\xfd\x00\x01\xff\xff"       # a header with a 65535-byte length
    out = parser.feed(junk + PING_1)
    assert len(out) == 1 and out[0].instruction == proto.INST_PING


def test_reset_drops_a_half_packet():
    parser = proto.StreamParser()
    assert parser.feed(PING_1[:6]) == [] and parser.pending == 6
    parser.reset()
    assert parser.feed(PING_1) and parser.pending == 0


def test_status_packets_carry_the_error_byte():
    (p,) = proto.StreamParser().feed(proto.status(4, proto.ERR_ACCESS | proto.ERR_ALERT, b"\x01\x02"))
    assert (p.servo_id, p.instruction, p.params) == (4, proto.INST_STATUS, b"\x87\x01\x02")


def test_encode_rejects_a_bad_id():
    with pytest.raises(ValueError, match="0..254"):
        proto.encode(300, proto.INST_PING)
