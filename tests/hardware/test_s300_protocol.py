import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reflex_gym.hardware.s300 import (
    PROTOCOL_1_02,
    PROTOCOL_1_03,
    SIZE_FROM_BYTE_4,
    SIZE_FROM_BYTE_8,
    SIZE_FROM_BYTE_12,
    TELEGRAM_BYTES_541,
    TelegramError,
    TelegramStream,
    crc16_ccitt_false,
    decode_telegram,
    encode_telegram,
)
from reflex_gym.scan import Scan


def crc_bitwise(data: bytes) -> int:
    """Independent CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, MSB first, no xor out."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


def test_crc_check_value():
    assert crc16_ccitt_false(b"123456789") == 0x29B1 == crc_bitwise(b"123456789")


WORDS = np.full(541, 0x23E8, dtype=np.uint16)  # the thesis's E8 23: reflector at 1000 cm
WORDS[0] = 0x0064  # 100 cm
WORDS[540] = 0x1FFF  # no return


def golden_102() -> bytes:
    """A 1.02 telegram spelled out byte by byte from the table in docs/architecture.md, section 5."""
    body = bytes.fromhex("0000000000000228FF07020100002A0000000500BBBB1111")
    body += WORDS.astype("<u2").tobytes()
    return body + crc_bitwise(body[4:]).to_bytes(2, "little")


def test_golden_telegram_protocol_102():
    raw = golden_102()
    assert len(raw) == TELEGRAM_BYTES_541 == 1108
    assert raw[6:8] == b"\x02\x28"  # 552 words: from byte 4 through the CRC
    tel = decode_telegram(raw)
    assert (tel.protocol, tel.size_convention, tel.device_address, tel.status) == (
        "1.02",
        SIZE_FROM_BYTE_4,
        7,
        0,
    )
    assert (tel.scan_number, tel.telegram_number, tel.range_id) == (42, 5, 0x1111)
    scan = tel.to_scan()
    assert scan.ranges_m[0] == 1.0 and scan.ranges_m[1] == 10.0 and scan.reflector[1]
    assert np.isinf(scan.ranges_m[540])
    assert encode_telegram(WORDS, protocol=PROTOCOL_1_02, scan_number=42, telegram_number=5) == raw


@pytest.mark.parametrize(
    ("protocol", "conv", "size"),
    [
        (PROTOCOL_1_02, SIZE_FROM_BYTE_4, 552),
        (PROTOCOL_1_03, SIZE_FROM_BYTE_8, 550),
        (PROTOCOL_1_03, SIZE_FROM_BYTE_12, 547),
    ],
)
def test_all_three_size_conventions_round_trip(protocol, conv, size):
    raw = encode_telegram(
        WORDS, protocol=protocol, size_convention=conv, scan_number=7, status=1, device_address=8
    )
    assert len(raw) == 1108 and int.from_bytes(raw[6:8], "big") == size
    assert raw[10:12] == (b"\x02\x01" if protocol == PROTOCOL_1_02 else b"\x03\x01")
    tel = decode_telegram(raw)
    assert tel.size_convention == conv and tel.protocol == protocol
    assert tel.status == 1 and tel.device_address == 8 and tel.scan_number == 7
    assert np.array_equal(tel.words, WORDS)


def test_scan_round_trips_through_a_telegram():
    rng = np.random.default_rng(0)
    scan = Scan(np.round(rng.uniform(0.1, 29.9, 541), 2), rng.random(541) < 0.05, scan_number=123)
    tel = decode_telegram(encode_telegram(scan))
    assert tel.scan_number == 123 and tel.to_scan().to_bytes() == scan.to_bytes()


@pytest.mark.parametrize(
    ("offset", "value", "field"),
    [
        (0, 1, "reply header"),
        (4, 1, "data block number"),
        (8, 0xFE, "coordination flag"),
        (6, 3, "size"),
    ],
)
def test_header_errors_name_the_byte(offset, value, field):
    raw = bytearray(encode_telegram(WORDS))
    raw[offset] = value
    with pytest.raises(TelegramError) as info:
        decode_telegram(bytes(raw))
    assert info.value.offset == offset and info.value.field == field
    assert str(info.value).startswith(f"byte {offset}: {field}")


def test_crc_error_and_other_blocks():
    raw = bytearray(encode_telegram(WORDS))
    raw[500] ^= 0x10
    with pytest.raises(TelegramError, match="byte 1106: CRC"):
        decode_telegram(bytes(raw))
    io = bytearray(encode_telegram(WORDS))
    io[20:22] = b"\xaa\xaa"
    io[-2:] = crc16_ccitt_false(bytes(io[4:-2])).to_bytes(2, "little")
    with pytest.raises(TelegramError, match="I/O data"):
        decode_telegram(bytes(io))


def telegrams(n, **kw):
    return [encode_telegram(WORDS, scan_number=k, **kw) for k in range(n)]


def test_stream_with_garbage_splits_and_corruption():
    good = telegrams(5)
    bad = bytearray(good[2])
    bad[700] ^= 0xFF  # corrupted payload
    data = (
        b"\x01\x02garbage"
        + good[0]
        + b"\x00" * 7
        + good[1]
        + bytes(bad)
        + b"\xff" * 3
        + good[3]
        + good[4]
    )
    rng = np.random.default_rng(1)
    cuts = np.sort(rng.choice(len(data), 40, replace=False))
    stream = TelegramStream()
    got = []
    for a, b in zip([0, *cuts], [*cuts, len(data)], strict=True):
        got += stream.feed(data[a:b])
    assert [t.scan_number for t in got] == [0, 1, 3, 4]
    s = stream.stats
    assert s.telegrams == 4 and s.crc_failures >= 1
    assert s.bytes_received == len(data)
    # every byte is either in a good telegram or counted as skipped (nothing left waiting)
    assert s.skipped_bytes + 4 * 1108 + stream.buffered_bytes == len(data)
    assert stream.latest.scan_number == 4


def test_stream_skips_other_block_types():
    io = bytearray(encode_telegram(WORDS))
    io[20:22] = b"\xcc\xcc"
    io[-2:] = crc16_ccitt_false(bytes(io[4:-2])).to_bytes(2, "little")
    stream = TelegramStream()
    got = stream.feed(bytes(io) + telegrams(1)[0])
    assert len(got) == 1 and stream.stats.other_blocks == 1


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=4000))
def test_fuzz_random_bytes_never_raise_nor_decode(data):
    stream = TelegramStream()
    got = stream.feed(data)
    accepted = sum(24 + 2 * t.num_beams + 2 for t in got)
    s = stream.stats
    assert s.bytes_received == len(data)
    assert s.skipped_bytes + accepted + stream.buffered_bytes == len(
        data
    )  # every byte accounted for


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 1108 * 8 - 1), st.lists(st.integers(1, 3000), max_size=6))
def test_fuzz_bit_flips_are_never_accepted_and_the_stream_resyncs(bit, cuts):
    good = telegrams(3)
    bad = bytearray(good[1])
    bad[bit // 8] ^= 1 << (bit % 8)
    data = good[0] + bytes(bad) + good[2]
    stream = TelegramStream()
    got = []
    pos = 0
    for c in sorted(set(cuts)):
        got += stream.feed(data[pos:c])
        pos = max(pos, c)
    got += stream.feed(data[pos:])
    # the corrupted telegram is dropped (the CRC catches every single-bit error in bytes
    # 4..1107; a flip in bytes 0-3 breaks the reply header) and the next one is found again
    assert [t.scan_number for t in got] == [0, 2]
    assert all(np.array_equal(t.words, WORDS) for t in got)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 1107))
def test_fuzz_truncated_telegram_then_good_one(cut):
    good = telegrams(2)
    stream = TelegramStream()
    got = stream.feed(good[0][:cut] + good[1])
    assert [t.scan_number for t in got][-1:] == [1]


def test_a_chance_crc_match_at_a_shorter_length_does_not_lose_the_telegram():
    # regression: a 1.03 telegram's size field also reads as 1.02's "from byte 4" length
    # (4 bytes shorter); when the CRC matched there by chance (1 in 65536) the real telegram
    # was dropped. Build such a telegram: search scan numbers until the 1104-byte prefix's
    # last two bytes equal its CRC.
    rng = np.random.default_rng(5)
    words = rng.integers(0, 0x3FFF, 541).astype(np.uint16)
    for n in range(400_000):
        raw = encode_telegram(words, protocol=PROTOCOL_1_03, scan_number=n)
        if int.from_bytes(raw[1102:1104], "little") == crc16_ccitt_false(raw[4:1102]):
            break
    else:
        pytest.skip("no chance collision found")
    stream = TelegramStream()
    got = stream.feed(raw + encode_telegram(words, scan_number=n + 1))
    assert [t.scan_number for t in got] == [n, n + 1]


def _short_103_with_even_crc(beams: int = 100) -> bytes:
    """A 1.03 telegram of ``beams`` words (size counted from byte 8) whose CRC's high and low
    bytes are equal: its 6-bytes-longer "from byte 12" reading verifies too when the next
    telegram's zero header follows."""
    rng = np.random.default_rng(beams)
    words = rng.integers(0, 0x3FFF, beams).astype(np.uint16)
    for n in range(200_000):
        raw = encode_telegram(words, protocol=PROTOCOL_1_03, scan_number=n)
        if raw[-1] == raw[-2]:
            return raw
    raise AssertionError("no telegram with an even CRC found")


def test_a_short_103_telegram_is_not_read_6_bytes_longer_nor_is_the_next_one_lost():
    short = _short_103_with_even_crc()
    n = int.from_bytes(short[14:18], "little")
    full = encode_telegram(WORDS, protocol=PROTOCOL_1_03, scan_number=n + 1)
    stream = TelegramStream()
    got = stream.feed(short + full)
    assert [(t.scan_number, t.num_beams) for t in got] == [(n, 100), (n + 1, 541)]
    assert got[0].size_convention == SIZE_FROM_BYTE_8
    assert stream.stats.skipped_bytes == 0 and stream.stats.crc_failures == 0


@pytest.mark.parametrize("count", [1, 3])
def test_the_last_short_telegram_of_a_recording_is_delivered(count):
    words = np.arange(100, dtype=np.uint16)
    data = b"".join(
        encode_telegram(words, protocol=PROTOCOL_1_03, scan_number=k) for k in range(count)
    )
    stream = TelegramStream()
    got = stream.feed(data)
    assert [t.scan_number for t in got] == list(range(count))
    assert stream.buffered_bytes == 0 and stream.flush() == 0
    assert stream.stats.skipped_bytes == 0


def test_a_stream_keeps_to_its_convention_and_counts_a_change():
    def tel(conv, k):
        return encode_telegram(
            WORDS[:200], protocol=PROTOCOL_1_03, size_convention=conv, scan_number=k
        )

    stream = TelegramStream()
    got = stream.feed(b"".join(tel(SIZE_FROM_BYTE_8, k) for k in range(3)))
    assert len(got) == 3 and stream.convention == SIZE_FROM_BYTE_8
    # one telegram that verifies only under another convention: not taken (a corrupted
    # telegram passes one convention's CRC by chance far more often than the scanner
    # changes its configuration)
    got = stream.feed(tel(SIZE_FROM_BYTE_12, 3) + tel(SIZE_FROM_BYTE_8, 4))
    assert [t.scan_number for t in got] == [4]
    assert stream.stats.crc_failures == 1 and stream.stats.convention_changes == 0
    # two in a row: the scanner did change; both are delivered and the change counted
    got = stream.feed(tel(SIZE_FROM_BYTE_12, 5) + tel(SIZE_FROM_BYTE_12, 6))
    assert [t.scan_number for t in got] == [5, 6]
    assert stream.convention == SIZE_FROM_BYTE_12 and stream.stats.convention_changes == 1
    got = stream.feed(tel(SIZE_FROM_BYTE_12, 7))
    assert [t.scan_number for t in got] == [7]
    s = stream.stats
    assert (
        s.skipped_bytes + sum(len(tel(SIZE_FROM_BYTE_8, 0)) for _ in range(7)) == s.bytes_received
    )


def test_a_kept_convention_tests_one_crc_per_telegram_start():
    # a corrupted telegram whose bytes verify as a "from byte 12" reading is dropped once
    # the stream keeps to "from byte 8" (before, any of the three readings could pass)
    stream = TelegramStream()
    stream.feed(b"".join(encode_telegram(WORDS, scan_number=k) for k in range(3)))
    forged = bytearray(encode_telegram(WORDS[:-3], size_convention=SIZE_FROM_BYTE_12))
    forged[14:18] = (3).to_bytes(4, "little")
    forged[-2:] = crc16_ccitt_false(bytes(forged[4:-2])).to_bytes(2, "little")
    got = stream.feed(bytes(forged) + encode_telegram(WORDS, scan_number=4))
    assert [t.scan_number for t in got] == [4]
    assert stream.stats.crc_failures == 1
