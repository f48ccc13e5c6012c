"""Finding S300 telegrams in an arbitrary byte stream.

Bytes arrive split anywhere, with garbage before and between telegrams and corrupted ones
among them. :class:`TelegramStream` keeps a buffer, looks for the start of a telegram (six
zero bytes, the coordination flag ``FF`` two bytes later), reads the size field, and accepts
the shortest reading whose CRC verifies (after a few telegrams, only the size convention the
stream has shown); on a CRC failure it drops one byte and searches again
(docs/architecture.md, section 5). Nothing that arrives is lost silently: every
byte ends up in a telegram or in ``skipped_bytes``, and every refused telegram in a counter.
"""

from __future__ import annotations

from dataclasses import dataclass

from reflex_gym.hardware.s300.protocol import (
    BLOCK_IO,
    BLOCK_MEASURED,
    BLOCK_REFLECTOR,
    MAX_TELEGRAM_BYTES,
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
        convention_changes: times the stream changed its size convention after it had kept
            to one (:class:`TelegramStream`).
    """

    bytes_received: int = 0
    telegrams: int = 0
    crc_failures: int = 0
    skipped_bytes: int = 0
    other_blocks: int = 0
    malformed: int = 0
    convention_changes: int = 0


class TelegramStream:
    """Incremental telegram finder; ``feed()`` bytes, get the telegrams completed by them.

    Framing: at a telegram start, the lengths the size field may mean
    (:func:`~reflex_gym.hardware.s300.protocol.candidate_lengths`) are tried shortest first,
    and the first whose CRC verifies is taken (a verified telegram is delivered at once,
    never held back for the bytes a longer reading would need). After :data:`LOCK_AFTER`
    telegrams in a row with one size convention the stream keeps to it (:attr:`convention`):
    only that length is tested, so the CRC's chance of passing a corrupted telegram stays
    1 in 65536 instead of one chance per convention. A stream that changes convention shows
    it by two telegrams in a row that verify only under the new one: both are delivered and
    :attr:`StreamStats.convention_changes` counts it; a single one is counted as a CRC
    failure.
    """

    #: telegrams in a row with one size convention after which the stream keeps to it
    LOCK_AFTER = 3

    def __init__(self) -> None:
        self._buf = bytearray()
        self.stats = StreamStats()
        self.latest: MeasuredDataTelegram | None = None
        self.last_error: TelegramError | None = None
        #: the size convention the stream keeps to (``None`` until it has shown one)
        self.convention: str | None = None
        self._run_convention: str | None = None
        self._run = 0
        # a telegram that verified only under another convention than the kept one:
        # (convention, telegram or None for another block type, its bytes)
        self._pending: tuple[str, MeasuredDataTelegram | None, int] | None = None

    @property
    def buffered_bytes(self) -> int:
        """Bytes waiting for more data (the start of a telegram not yet complete, or one
        that awaits a second telegram of a new size convention)."""
        return len(self._buf) + (self._pending[2] if self._pending else 0)

    def _verifies(self, buf: bytearray, i: int, total: int) -> bool:
        return int.from_bytes(buf[i + total - 2 : i + total], "little") == crc16_ccitt_false(
            bytes(buf[i + 4 : i + total - 2])
        )

    def _counted(self, conv: str, out: list[MeasuredDataTelegram], tel) -> bool:
        """Book a verified telegram of convention ``conv`` (``tel`` None: another block
        type); False when it is held back (a possible change of convention)."""
        if self.convention is not None and conv != self.convention:
            pending = self._pending
            if pending is None or pending[0] != conv:
                if pending is not None:
                    self._drop_pending()
                return False
            # a second one in a row: the stream did change its convention
            self.stats.convention_changes += 1
            self.convention = conv
            self._pending = None
            if pending[1] is not None:
                self._deliver(pending[1], out)
            self._run_convention, self._run = conv, 1
        elif self._pending is not None:
            self._drop_pending()  # the kept convention again: that one verified by chance
        if conv == self._run_convention:
            self._run += 1
        else:
            self._run_convention, self._run = conv, 1
        if self.convention is None and self._run >= self.LOCK_AFTER:
            self.convention = conv
        if tel is not None:
            self._deliver(tel, out)
        return True

    def _deliver(self, tel: MeasuredDataTelegram, out: list[MeasuredDataTelegram]) -> None:
        self.stats.telegrams += 1
        out.append(tel)
        self.latest = tel

    def _drop_pending(self) -> None:
        if self._pending is not None:
            self.stats.crc_failures += 1
            self.stats.skipped_bytes += self._pending[2]
            self._pending = None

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
            if self.convention is not None:
                # the kept convention first, then the others (a change shows itself)
                cands = sorted(cands, key=lambda c: c[1] != self.convention)
            matched = None
            wait = False
            for total, conv in cands:
                if len(buf) < i + total:
                    wait = True  # this reading needs bytes that have not come yet
                    break
                if self._verifies(buf, i, total):
                    matched = (total, conv)
                    break
            if matched is None:
                if wait:
                    stats.skipped_bytes += i - pos
                    pos = i
                    break
                stats.crc_failures += 1
                stats.skipped_bytes += i + 1 - pos
                pos = i + 1
                continue
            total, conv = matched
            raw = bytes(buf[i : i + total])
            try:
                tel = decode_telegram(raw)
            except TelegramError as exc:
                self.last_error = exc
                block = int.from_bytes(raw[20:22], "little") if len(raw) >= 22 else -1
                if exc.field == "block type" and block in (BLOCK_IO, BLOCK_REFLECTOR):
                    stats.skipped_bytes += i - pos
                    if self._counted(conv, out, None):
                        stats.other_blocks += 1
                        stats.skipped_bytes += total
                    else:
                        self._pending = (conv, None, total)
                    pos = i + total
                else:
                    stats.malformed += 1
                    stats.skipped_bytes += i + 1 - pos
                    pos = i + 1
                continue
            stats.skipped_bytes += i - pos
            if not self._counted(conv, out, tel):
                self._pending = (conv, tel, total)
            pos = i + total
        del buf[:pos]
        if len(buf) > 2 * MAX_TELEGRAM_BYTES:  # cannot happen with the logic above; bound it anyway
            stats.skipped_bytes += len(buf) - MAX_TELEGRAM_BYTES
            del buf[: len(buf) - MAX_TELEGRAM_BYTES]
        return out

    def flush(self) -> int:
        """Count the buffered remainder as skipped (end of a recording); returns it. A
        telegram held back as a possible change of convention is counted as a CRC failure."""
        n = self.buffered_bytes
        self._drop_pending()
        self.stats.skipped_bytes += len(self._buf)
        self._buf.clear()
        return n


assert BLOCK_MEASURED == 0xBBBB
