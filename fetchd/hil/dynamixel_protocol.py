"""Dynamixel Protocol 2.0 framing for the emulator: CRC16, byte stuffing, packets, a stream parser.

Why a codec of our own when dynamixel-sdk has one: this is the *servo's* side
of the wire, and an independent implementation is what makes the emulator a
witness rather than a mirror -- a framing bug in the SDK (or in how the driver
uses it) shows up as a failed exchange instead of cancelling out. Nothing but
the emulator uses this module; the driver speaks through the SDK only.

A packet on the wire::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | params (stuffed) | CRC_L CRC_H

``LEN`` counts the instruction, the stuffed parameters and the CRC; the CRC
(polynomial 0x8005, initial value 0, no reflection) covers everything before
it, header included. Stuffing inserts an extra ``FD`` after every
``FF FF FD`` inside instruction + parameters so the header never appears in a
payload.
"""

from __future__ import annotations

from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC

INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REBOOT = 0x08
INST_STATUS = 0x55
INST_SYNC_READ = 0x82
INST_SYNC_WRITE = 0x83
INST_BULK_READ = 0x92
INST_BULK_WRITE = 0x93

#: status packet error byte (low 7 bits: the result; bit 7: a hardware error is latched)
ERR_NONE = 0x00
ERR_RESULT_FAIL = 0x01
ERR_INSTRUCTION = 0x02
ERR_CRC = 0x03
ERR_DATA_RANGE = 0x04
ERR_DATA_LENGTH = 0x05
ERR_DATA_LIMIT = 0x06
ERR_ACCESS = 0x07
ERR_ALERT = 0x80

#: the largest LEN the emulator accepts; anything longer is line noise, not a packet
MAX_LENGTH = 1024


def _crc_table() -> list[int]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray) -> int:
    """The Protocol 2.0 CRC-16 (poly 0x8005, init 0, MSB first) of ``data``."""
    crc = 0
    for b in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(payload: bytes | bytearray) -> bytes:
    """``payload`` with an ``FD`` inserted after each ``FF FF FD``."""
    out = bytearray()
    for b in payload:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(payload: bytes | bytearray) -> bytes:
    """Undo :func:`stuff`: drop the ``FD`` that follows each ``FF FF FD``."""
    out = bytearray()
    i, n = 0, len(payload)
    while i < n:
        b = payload[i]
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF \
                and i + 1 < n and payload[i + 1] == 0xFD:
            i += 1
        i += 1
    return bytes(out)


def encode(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """One framed packet: header, id, length, instruction, stuffed params, CRC."""
    if not 0 <= servo_id <= 0xFE:
        raise ValueError(f"servo id must be 0..254, got {servo_id}")
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    head = HEADER + bytes([servo_id, length & 0xFF, length >> 8])
    crc = crc16(head + body)
    return head + body + bytes([crc & 0xFF, crc >> 8])


def status(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A status (reply) packet: instruction 0x55, the error byte, then the data."""
    return encode(servo_id, INST_STATUS, bytes([error & 0xFF]) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """One received packet, parameters unstuffed; ``crc_ok`` False when the CRC did not match."""

    servo_id: int
    instruction: int
    params: bytes
    crc_ok: bool = True


class StreamParser:
    """Turns a byte stream into packets, resynchronising on the header after noise.

    Never raises on input: bytes that cannot start a packet are skipped and
    counted in :attr:`dropped_bytes`; packets whose CRC fails are returned with
    ``crc_ok=False`` (a servo answers those with a CRC error) and counted in
    :attr:`crc_errors`. :meth:`reset` throws away a half-received packet (the
    emulator calls it when the line has been idle, as a servo's receive timeout
    does), so a garbage length field cannot swallow the next real packet.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.dropped_bytes = 0
        self.crc_errors = 0
        self.packets = 0

    @property
    def pending(self) -> int:
        """Bytes held towards a packet not yet complete."""
        return len(self._buf)

    def reset(self) -> None:
        self.dropped_bytes += len(self._buf)
        self._buf.clear()

    def feed(self, data: bytes) -> list[Packet]:
        self._buf.extend(data)
        out: list[Packet] = []
        while True:
            start = self._buf.find(HEADER)
            if start < 0:
                # keep a possible header prefix at the end; drop the rest
                keep = 0
                for k in (3, 2, 1):
                    if len(self._buf) >= k and self._buf[-k:] == HEADER[:k]:
                        keep = k
                        break
                self.dropped_bytes += len(self._buf) - keep
                del self._buf[:len(self._buf) - keep]
                return out
            if start:
                self.dropped_bytes += start
                del self._buf[:start]
            if len(self._buf) < 7:
                return out
            length = self._buf[5] | (self._buf[6] << 8)
            if length < 3 or length > MAX_LENGTH:
                self.dropped_bytes += 1
                del self._buf[:1]
                continue
            total = 7 + length
            if len(self._buf) < total:
                return out
            raw = bytes(self._buf[:total])
            del self._buf[:total]
            crc_ok = crc16(raw[:-2]) == (raw[-2] | (raw[-1] << 8))
            body = unstuff(raw[7:-2])
            self.packets += 1
            if not crc_ok:
                self.crc_errors += 1
            out.append(Packet(raw[4], body[0], body[1:], crc_ok))
