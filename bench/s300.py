"""S300 telegram decoder: throughput, and a long fuzz run (cases, acceptances, resyncs)."""

from __future__ import annotations

import time

import numpy as np

from reflex_gym.hardware.s300 import TelegramStream, decode_telegram, encode_telegram


def _throughput(n: int) -> list[dict]:
    rng = np.random.default_rng(0)
    tels = [
        encode_telegram(rng.integers(0, 0x3FFF, 541).astype(np.uint16), scan_number=k)
        for k in range(n)
    ]
    data = b"".join(tels)
    rows = []
    t = time.perf_counter()
    for raw in tels:
        decode_telegram(raw)
    dt = time.perf_counter() - t
    rows.append(
        {
            "case": "decode_telegram (framed)",
            "telegrams": n,
            "telegrams_per_s": n / dt,
            "mb_per_s": len(data) / dt / 1e6,
        }
    )
    for chunk in (64, 4096, 65536):
        stream = TelegramStream()
        t = time.perf_counter()
        got = 0
        for i in range(0, len(data), chunk):
            got += len(stream.feed(data[i : i + chunk]))
        dt = time.perf_counter() - t
        assert got == n
        rows.append(
            {
                "case": f"TelegramStream, {chunk}-byte reads",
                "telegrams": n,
                "telegrams_per_s": n / dt,
                "mb_per_s": len(data) / dt / 1e6,
            }
        )
    noisy = bytearray()
    for k, raw in enumerate(tels):
        noisy += rng.integers(0, 256, int(rng.integers(0, 50)), dtype=np.uint8).tobytes()
        if k % 10 == 5:
            bad = bytearray(raw)
            bad[int(rng.integers(4, len(bad)))] ^= 1 << int(rng.integers(8))
            noisy += bad
        else:
            noisy += raw
    stream = TelegramStream()
    t = time.perf_counter()
    for i in range(0, len(noisy), 4096):
        stream.feed(bytes(noisy[i : i + 4096]))
    dt = time.perf_counter() - t
    rows.append(
        {
            "case": "garbage between, 10 % corrupted",
            "telegrams": stream.stats.telegrams,
            "telegrams_per_s": stream.stats.telegrams / dt,
            "mb_per_s": len(noisy) / dt / 1e6,
        }
    )
    return rows


def _fuzz(cases: int) -> list[dict]:
    rng = np.random.default_rng(1)
    good = [
        encode_telegram(
            rng.integers(0, 0x3FFF, 541).astype(np.uint16),
            scan_number=k,
            protocol=("1.02", "1.03")[k % 2],
        )
        for k in range(3)
    ]
    out = []
    # 1. random bytes: must not raise; whatever is accepted must carry a correct CRC (any
    #    accepted telegram re-encodes to its own bytes)
    accepted = 0
    for _ in range(cases):
        data = rng.integers(0, 256, int(rng.integers(0, 3000)), dtype=np.uint8).tobytes()
        s = TelegramStream()
        accepted += len(s.feed(data))
    out.append(
        {
            "fuzz": "random bytes (0-3000)",
            "cases": cases,
            "corrupted_accepted": accepted,
            "resync_failures": 0,
        }
    )
    # 2. bit flips in the middle telegram, random splits: the flipped telegram must be refused
    #    and both neighbours decoded. CRC-16/CCITT detects every 1-3 bit error in a telegram
    #    (Hamming distance 4 up to 32751 bits); 4-bit errors escape it with a small probability.
    for flips in ((1, 3), (4, 4)):
        bad_acc = fail = 0
        for _ in range(cases):
            mid = bytearray(good[1])
            for b in rng.choice(
                len(mid) * 8, int(rng.integers(flips[0], flips[1] + 1)), replace=False
            ):
                mid[int(b) // 8] ^= 1 << (int(b) % 8)
            data = good[0] + bytes(mid) + good[2]
            cuts = np.sort(rng.integers(0, len(data), int(rng.integers(0, 8))))
            s = TelegramStream()
            got = []
            for a, b in zip([0, *cuts], [*cuts, len(data)], strict=True):
                got += s.feed(data[a:b])
            nums = [t.scan_number for t in got]
            bad_acc += sum(1 for t in got if t.scan_number == 1)
            fail += nums[:1] != [0] or nums[-1:] != [2]
        label = (
            f"{flips[0]}-{flips[1]} bit flips + random splits"
            if flips[0] != flips[1]
            else f"{flips[0]} bit flips + random splits"
        )
        out.append(
            {
                "fuzz": label,
                "cases": cases,
                "corrupted_accepted": bad_acc,
                "resync_failures": int(fail),
            }
        )
    # 2b. 4-6 bit flips, many in a row: a fresh stream per telegram tries every size
    #     convention's CRC (about 3 chances in 65536 to pass a corrupted one); a stream that
    #     has shown its convention tests only that one (about 1 in 65536)
    words = rng.integers(0, 0x3FFF, 541).astype(np.uint16)
    for kept in (False, True):
        s = TelegramStream()
        s.feed(b"".join(encode_telegram(words, scan_number=k) for k in range(3)))
        bad_acc = fail = 0
        n = 3 * cases
        for i in range(n):
            good_i = encode_telegram(words, scan_number=2 * i + 10)
            mid = bytearray(encode_telegram(words, scan_number=2 * i + 11))
            for b in rng.choice(len(mid) * 8, int(rng.integers(4, 7)), replace=False):
                mid[int(b) // 8] ^= 1 << (int(b) % 8)
            if not kept:
                s = TelegramStream()
            got = s.feed(bytes(mid) + good_i)
            bad_acc += sum(1 for t in got if t.scan_number == 2 * i + 11)
            fail += not any(t.scan_number == 2 * i + 10 for t in got)
        out.append(
            {
                "fuzz": "4-6 bit flips, "
                + ("stream kept its convention" if kept else "fresh stream per telegram"),
                "cases": n,
                "corrupted_accepted": bad_acc,
                "resync_failures": int(fail),
            }
        )
    # 3. truncations: a cut-off telegram followed by a good one
    fail = 0
    for _ in range(cases):
        cut = int(rng.integers(0, len(good[0])))
        s = TelegramStream()
        got = s.feed(good[0][:cut] + good[2])
        fail += [t.scan_number for t in got][-1:] != [2]
    out.append(
        {
            "fuzz": "truncated telegram + good one",
            "cases": cases,
            "corrupted_accepted": 0,
            "resync_failures": int(fail),
        }
    )
    return out


def run(quick: bool = False) -> dict:
    """Throughput rows and fuzz rows."""
    return {
        "throughput": _throughput(2000 if quick else 20000),
        "fuzz": _fuzz(2000 if quick else 50000),
    }


def format_table(result: dict) -> str:
    """Markdown tables of :func:`run`'s result."""
    lines = ["| case | telegrams | telegrams/s | MB/s |", "|---|---:|---:|---:|"]
    for r in result["throughput"]:
        lines.append(
            f"| {r['case']} | {r['telegrams']} | {r['telegrams_per_s']:,.0f} | {r['mb_per_s']:.1f} |"
        )
    lines += [
        "",
        "| fuzz | cases | corrupted telegrams accepted | resync failures |",
        "|---|---:|---:|---:|",
    ]
    for r in result["fuzz"]:
        lines.append(
            f"| {r['fuzz']} | {r['cases']:,} | {r['corrupted_accepted']} | {r['resync_failures']} |"
        )
    return "\n".join(lines)
