"""Finding S300 telegrams in an arbitrary byte stream.

Bytes arrive split anywhere, with garbage before and between telegrams and corrupted ones
among them. :class:`TelegramStream` keeps a buffer, looks for the start of a telegram (six
zero bytes, the coordination flag ``FF`` two bytes later), reads the size field, and accepts
the telegram when the CRC matches one of the size conventions; on a CRC failure it drops one
byte and searches again (docs/architecture.md, section 5). Nothing that arrives is lost silently: every
byte ends up in a telegram or in ``skipped_bytes``, and every refused telegram in a counter.
"""

from __future__ import annotations

from dataclasses import dataclass

from reflex_gym.hardware.s300.protocol import (
    BLOCK_IO,
    BLOCK_MEASURED,
    BLOCK_REFLECTOR,
    MAX_TELEGRAM_BYTES,
    TELEGRAM_BYTES_541,
    MeasuredDataTelegram,
    TelegramError,
    candidate_lengths,
    crc16_ccitt_false,
    decode_telegram,
)

__all__ = ["StreamStats", "TelegramStream"]

_SYNC = b"\x00\x00\x00\x00\x00\x00"


@dataclass
class StreamStats:
    """Counters of a :class:`TelegramStream`.

    Attributes:
        bytes_received: everything fed in.
        telegrams: valid measured-data telegrams decoded.
        crc_failures: telegram starts whose CRC matched no size convention.
        skipped_bytes: bytes that belonged to no valid telegram.
        other_blocks: valid telegrams of another block type (I/O, reflector data), skipped.
        malformed: telegrams with a valid CRC but a bad field (protocol, range id, ...).
    """

    bytes_received: int = 0
    telegrams: int = 0
    crc_failures: int = 0
    skipped_bytes: int = 0
    other_blocks: int = 0
    malformed: int = 0


class TelegramStream:
    """Incremental telegram finder; ``feed()`` bytes, get the telegrams completed by them."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.stats = StreamStats()
        self.latest: MeasuredDataTelegram | None = None
        self.last_error: TelegramError | None = None
        self._last_length = 0

    @property
    def buffered_bytes(self) -> int:
        """Bytes waiting for more data (the start of a telegram not yet complete)."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[MeasuredDataTelegram]:
        """Add ``data``; return the measured-data telegrams it completed, oldest first."""
        self.stats.bytes_received += len(data)
        self._buf += data
        out: list[MeasuredDataTelegram] = []
        buf = self._buf
        pos = 0
        stats = self.stats
        while True:
            i = buf.find(_SYNC, pos)
            if i < 0:
                # keep a tail that may be the beginning of the next sync pattern
                keep_from = max(pos, len(buf) - (len(_SYNC) - 1))
                stats.skipped_bytes += keep_from - pos
                pos = keep_from
                break
            if len(buf) < i + 12:
                if len(buf) >= i + 9 and buf[i + 8] != 0xFF:
                    stats.skipped_bytes += i + 1 - pos
                    pos = i + 1
                    continue
                stats.skipped_bytes += i - pos
                pos = i
                break
            if buf[i + 8] != 0xFF:
                stats.skipped_bytes += i + 1 - pos
                pos = i + 1
                continue
            cands = candidate_lengths(bytes(buf[i : i + 12]))
            if cands and len(buf) < i + cands[-1][0]:
                # wait until every candidate length can be checked (at most one telegram)
                stats.skipped_bytes += i - pos
                pos = i
                break
            good = [
                total
                for total, _ in cands
                if int.from_bytes(buf[i + total - 2 : i + total], "little")
                == crc16_ccitt_false(bytes(buf[i + 4 : i + total - 2]))
            ]
            if not good:
                stats.crc_failures += 1
                stats.skipped_bytes += i + 1 - pos
                pos = i + 1
                continue
            # two lengths whose CRCs both match (one by chance, 1 in 65536): prefer the length
            # of the last good telegram, then a full 541-beam telegram
            matched = next((t for t in good if t == self._last_length), None) or next(
                (t for t in good if t == TELEGRAM_BYTES_541), good[-1]
            )
            raw = bytes(buf[i : i + matched])
            try:
                tel = decode_telegram(raw)
            except TelegramError as exc:
                self.last_error = exc
                block = int.from_bytes(raw[20:22], "little") if len(raw) >= 22 else -1
                if exc.field == "block type" and block in (BLOCK_IO, BLOCK_REFLECTOR):
                    stats.other_blocks += 1
                    stats.skipped_bytes += i + matched - pos
                    pos = i + matched
                else:
                    stats.malformed += 1
                    stats.skipped_bytes += i + 1 - pos
                    pos = i + 1
                continue
            stats.skipped_bytes += i - pos
            pos = i + matched
            self._last_length = matched
            stats.telegrams += 1
            out.append(tel)
            self.latest = tel
        del buf[:pos]
        if len(buf) > 2 * MAX_TELEGRAM_BYTES:  # cannot happen with the logic above; bound it anyway
            stats.skipped_bytes += len(buf) - MAX_TELEGRAM_BYTES
            del buf[: len(buf) - MAX_TELEGRAM_BYTES]
        return out

    def flush(self) -> int:
        """Count the buffered remainder as skipped (end of a recording); returns it."""
        n = len(self._buf)
        self.stats.skipped_bytes += n
        self._buf.clear()
        return n


assert BLOCK_MEASURED == 0xBBBB
