"""The S300 continuous data output telegram, measured-data block, as pure functions on bytes.

Layout (docs/architecture.md, section 5, as public drivers implement it; 541 words = 1108 bytes):

======  =====  ===============================  =========================================
offset  bytes  field                            encoding
======  =====  ===============================  =========================================
0-3     4      reply header                     ``00 00 00 00``
4-5     2      data block number                ``00 00``
6-7     2      telegram size, 16-bit words      big-endian, see below
8       1      coordination flag                ``FF``
9       1      device address                   ``07`` (``08`` for a slave)
10-11   2      protocol version                 ``02 01`` = 1.02, ``03 01`` = 1.03
12-13   2      status                           ``00 00`` normal, ``01 00`` lockout
14-17   4      scan number                      little-endian
18-19   2      telegram number                  little-endian
20-21   2      block type                       ``BB BB`` measured data
22-23   2      measurement range id             ``11 11`` (fields 2-5: ``22 22`` .. ``55 55``)
24-     2n     n measurement words              little-endian (see :mod:`reflex_gym.scan`)
last 2  2      CRC-16/CCITT-FALSE over 4..end   low byte first
======  =====  ===============================  =========================================

The size field counts differently by protocol and configuration: from byte 4 through the CRC
(1.02: ``total = 2 * size + 4``), from byte 8 through the CRC (1.03: ``2 * size + 8``), or
from byte 12 to before the CRC (1.03 with I/O or fields configured: ``2 * size + 14``). The
decoder tries each and lets the CRC decide.
"""

from __future__ import annotations

import binascii
from dataclasses import dataclass

import numpy as np

from reflex_gym.scan import S300_NUM_BEAMS, Scan

__all__ = [
    "BLOCK_IO",
    "BLOCK_MEASURED",
    "BLOCK_REFLECTOR",
    "HEADER_BYTES",
    "PROTOCOL_1_02",
    "PROTOCOL_1_03",
    "SIZE_FROM_BYTE_4",
    "SIZE_FROM_BYTE_8",
    "SIZE_FROM_BYTE_12",
    "TELEGRAM_BYTES_541",
    "MeasuredDataTelegram",
    "TelegramError",
    "candidate_lengths",
    "crc16_ccitt_false",
    "decode_telegram",
    "encode_telegram",
]

PROTOCOL_1_02 = "1.02"
PROTOCOL_1_03 = "1.03"
_PROTOCOL_BYTES = {PROTOCOL_1_02: b"\x02\x01", PROTOCOL_1_03: b"\x03\x01"}
_PROTOCOL_OF = {v: k for k, v in _PROTOCOL_BYTES.items()}

#: size conventions: what the size field counts, and the total length it implies
SIZE_FROM_BYTE_4 = "from byte 4 through CRC"
SIZE_FROM_BYTE_8 = "from byte 8 through CRC"
SIZE_FROM_BYTE_12 = "from byte 12 to before CRC"
_SIZE_OFFSET = {SIZE_FROM_BYTE_4: 4, SIZE_FROM_BYTE_8: 8, SIZE_FROM_BYTE_12: 14}
_DEFAULT_CONVENTION = {PROTOCOL_1_02: SIZE_FROM_BYTE_4, PROTOCOL_1_03: SIZE_FROM_BYTE_8}

BLOCK_MEASURED = 0xBBBB
BLOCK_IO = 0xAAAA
BLOCK_REFLECTOR = 0xCCCC
HEADER_BYTES = 24
CRC_BYTES = 2
#: a full 541-beam telegram
TELEGRAM_BYTES_541 = HEADER_BYTES + 2 * S300_NUM_BEAMS + CRC_BYTES
#: the largest telegram the decoder accepts: an S300 sends at most 541 words, so a bigger size
#: field is corruption (and must not make the stream reader wait for bytes that never come)
MAX_TELEGRAM_BYTES = TELEGRAM_BYTES_541
_RANGE_IDS = (0x1111, 0x2222, 0x3333, 0x4444, 0x5555)


class TelegramError(ValueError):
    """A telegram was refused; ``offset`` is the byte offset (in the telegram) of the problem."""

    def __init__(self, offset: int, field: str, problem: str) -> None:
        self.offset = offset
        self.field = field
        self.problem = problem
        super().__init__(f"byte {offset}: {field}: {problem}")


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor)."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True, eq=False)
class MeasuredDataTelegram:
    """A decoded measured-data telegram.

    Attributes:
        protocol: ``"1.02"`` or ``"1.03"``.
        size_convention: which of the three size-field conventions the CRC confirmed.
        device_address: 7 (master) or 8 (slave).
        status: 0 normal, 1 lockout.
        scan_number, telegram_number: the scanner's counters.
        range_id: 0x1111 (field 1) .. 0x5555.
        words: (n,) uint16 measurement words.
    """

    protocol: str
    size_convention: str
    device_address: int
    status: int
    scan_number: int
    telegram_number: int
    range_id: int
    words: np.ndarray

    @property
    def num_beams(self) -> int:
        """Number of measurement words."""
        return len(self.words)

    def to_scan(self, timestamp_s: float = 0.0) -> Scan:
        """The telegram as a :class:`~reflex_gym.scan.Scan` (needs all 541 beams)."""
        if self.num_beams != S300_NUM_BEAMS:
            raise TelegramError(
                HEADER_BYTES, "measurement words", f"{self.num_beams} words, a full scan has 541"
            )
        return Scan.from_words(self.words, timestamp_s=timestamp_s, scan_number=self.scan_number)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MeasuredDataTelegram):
            return NotImplemented
        return (
            self.protocol,
            self.size_convention,
            self.device_address,
            self.status,
            self.scan_number,
            self.telegram_number,
            self.range_id,
        ) == (
            other.protocol,
            other.size_convention,
            other.device_address,
            other.status,
            other.scan_number,
            other.telegram_number,
            other.range_id,
        ) and np.array_equal(self.words, other.words)

    __hash__ = None  # type: ignore[assignment]


def encode_telegram(
    words_or_scan: np.ndarray | Scan,
    *,
    protocol: str = PROTOCOL_1_03,
    size_convention: str | None = None,
    scan_number: int | None = None,
    telegram_number: int = 0,
    status: int = 0,
    device_address: int = 7,
    range_id: int = 0x1111,
) -> bytes:
    """A byte-exact measured-data telegram.

    ``size_convention`` defaults to 1.02's "from byte 4" and 1.03's "from byte 8"; the
    scan number defaults to the scan's own.
    """
    if isinstance(words_or_scan, Scan):
        words = words_or_scan.to_words()
        if scan_number is None:
            scan_number = words_or_scan.scan_number
    else:
        words = np.asarray(words_or_scan)
        if (
            words.ndim != 1
            or words.dtype.kind not in "ui"
            or (words < 0).any()
            or (words > 0xFFFF).any()
        ):
            raise ValueError("measurement words must be a 1-D array of integers in 0..0xFFFF")
    scan_number = 0 if scan_number is None else scan_number
    if protocol not in _PROTOCOL_BYTES:
        raise ValueError(f"protocol must be '1.02' or '1.03', got {protocol!r}")
    conv = size_convention or _DEFAULT_CONVENTION[protocol]
    if conv not in _SIZE_OFFSET:
        raise ValueError(f"unknown size convention {conv!r}")
    if not (0 <= scan_number < 2**32 and 0 <= telegram_number < 2**16 and 0 <= status < 2**16):
        raise ValueError("scan_number, telegram_number or status out of range")
    if device_address not in range(256) or range_id not in _RANGE_IDS:
        raise ValueError(f"bad device address {device_address} or range id {range_id:#x}")
    total = HEADER_BYTES + 2 * len(words) + CRC_BYTES
    size_words, rem = divmod(total - _SIZE_OFFSET[conv], 2)
    body = bytearray()
    body += b"\x00\x00\x00\x00"
    body += b"\x00\x00"
    body += int(size_words).to_bytes(2, "big")
    body += bytes([0xFF, device_address])
    body += _PROTOCOL_BYTES[protocol]
    body += int(status).to_bytes(2, "little")
    body += int(scan_number).to_bytes(4, "little")
    body += int(telegram_number).to_bytes(2, "little")
    body += BLOCK_MEASURED.to_bytes(2, "little")
    body += int(range_id).to_bytes(2, "little")
    body += np.asarray(words, dtype="<u2").tobytes()
    crc = crc16_ccitt_false(bytes(body[4:]))
    body += crc.to_bytes(2, "little")
    assert rem == 0 and len(body) == total
    return bytes(body)


def candidate_lengths(header: bytes) -> list[tuple[int, str]]:
    """Total telegram lengths (bytes) the size field may mean, smallest first.

    With the protocol bytes (``header`` of 12 bytes or more) only that protocol's conventions
    are listed: 1.02 counts from byte 4, 1.03 from byte 8 or from byte 12.
    """
    if len(header) < 8:
        raise TelegramError(len(header), "size", "need 8 bytes to read the size field")
    size = int.from_bytes(header[6:8], "big")
    proto = _PROTOCOL_OF.get(bytes(header[10:12])) if len(header) >= 12 else None
    out = []
    for conv, off in _SIZE_OFFSET.items():
        if proto is not None and (conv == SIZE_FROM_BYTE_4) != (proto == PROTOCOL_1_02):
            continue
        total = 2 * size + off
        if (
            HEADER_BYTES + CRC_BYTES <= total <= MAX_TELEGRAM_BYTES
            and (total - HEADER_BYTES - CRC_BYTES) % 2 == 0
        ):
            out.append((total, conv))
    return sorted(out)


def _check_header(data: bytes) -> None:
    if data[0:4] != b"\x00\x00\x00\x00":
        raise TelegramError(0, "reply header", f"expected 00 00 00 00, got {data[0:4].hex(' ')}")
    if data[4:6] != b"\x00\x00":
        raise TelegramError(4, "data block number", f"expected 00 00, got {data[4:6].hex(' ')}")
    if data[8] != 0xFF:
        raise TelegramError(8, "coordination flag", f"expected FF, got {data[8]:02X}")


def decode_telegram(data: bytes) -> MeasuredDataTelegram:
    """Decode exactly one telegram (``data`` is the whole telegram, nothing more).

    Raises :class:`TelegramError` naming the byte offset of the first problem; a CRC that
    matches none of the size conventions is reported at the CRC's offset.
    """
    data = bytes(data)
    if len(data) < HEADER_BYTES + CRC_BYTES:
        raise TelegramError(
            len(data), "length", f"{len(data)} bytes is shorter than a telegram header + CRC"
        )
    _check_header(data)
    matching = [(t, c) for t, c in candidate_lengths(data) if t == len(data)]
    if not matching:
        size = int.from_bytes(data[6:8], "big")
        raise TelegramError(
            6, "size", f"size field {size} matches no convention for a {len(data)}-byte telegram"
        )
    crc_got = int.from_bytes(data[-2:], "little")
    crc_want = crc16_ccitt_false(data[4:-2])
    if crc_got != crc_want:
        raise TelegramError(len(data) - 2, "CRC", f"got {crc_got:04X}, computed {crc_want:04X}")
    proto = _PROTOCOL_OF.get(data[10:12])
    if proto is None:
        raise TelegramError(10, "protocol version", f"unknown {data[10:12].hex(' ')}")
    conv = matching[0][1]
    if (conv == SIZE_FROM_BYTE_4 and proto != PROTOCOL_1_02) or (
        conv != SIZE_FROM_BYTE_4 and proto == PROTOCOL_1_02
    ):
        raise TelegramError(
            6, "size", f"size convention '{conv}' does not belong to protocol {proto}"
        )
    block = int.from_bytes(data[20:22], "little")
    if block != BLOCK_MEASURED:
        names = {BLOCK_IO: "I/O data", BLOCK_REFLECTOR: "reflector data"}
        raise TelegramError(
            20,
            "block type",
            f"{block:04X} ({names.get(block, 'unknown')}), expected BBBB measured data",
        )
    range_id = int.from_bytes(data[22:24], "little")
    if range_id not in _RANGE_IDS:
        raise TelegramError(22, "measurement range id", f"{range_id:04X} is not 1111..5555")
    words = np.frombuffer(data[HEADER_BYTES:-CRC_BYTES], dtype="<u2").astype(np.uint16)
    return MeasuredDataTelegram(
        protocol=proto,
        size_convention=conv,
        device_address=data[9],
        status=int.from_bytes(data[12:14], "little"),
        scan_number=int.from_bytes(data[14:18], "little"),
        telegram_number=int.from_bytes(data[18:20], "little"),
        range_id=range_id,
        words=words,
    )
