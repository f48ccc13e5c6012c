import json
import signal
import subprocess
import sys

import numpy as np

from reflex_gym.apps.cli import main


def test_cli_record_and_decode(tmp_path, capsys):
    rec = tmp_path / "rec.bin"
    assert (
        main(
            [
                "s300",
                "record",
                "--port",
                "loop://",
                "--emulate",
                "thesis-room",
                "--seconds",
                "0.5",
                "--out",
                str(rec),
            ]
        )
        == 0
    )
    data = rec.read_bytes()
    assert len(data) >= 5 * 1108
    # corrupt one telegram and prepend garbage: decode must say so
    bad = bytearray(b"\x55" * 10 + data)
    bad[10 + 1108 + 600] ^= 0x01
    rec.write_bytes(bytes(bad))
    capsys.readouterr()
    assert main(["s300", "decode", str(rec)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    n = len(data) // 1108
    assert out[0].startswith("scan ") and "protocol 1.03" in out[0]
    assert out[-1].startswith(f"{n - 1} telegrams, 1 CRC failures")
    assert main(["s300", "decode", str(rec), "--json"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.strip().splitlines()]
    tel, summary = lines[0], lines[-1]
    assert set(tel) == {
        "scan_number",
        "telegram_number",
        "protocol",
        "size_convention",
        "status",
        "ranges_m",
        "reflector",
    }
    assert (
        tel["protocol"] == "1.03" and len(tel["ranges_m"]) == 541 and len(tel["reflector"]) == 541
    )
    assert all(isinstance(r, float) or r is None for r in tel["ranges_m"])
    assert summary["telegrams"] == n - 1 and summary["crc_failures"] == 1
    assert summary["skipped_bytes"] >= 10 + 1108


def test_cli_view_prints_reflectors(capsys):
    assert (
        main(["s300", "view", "--port", "loop://", "--emulate", "thesis-room", "--scans", "2"]) == 0
    )
    out = capsys.readouterr().out
    assert out.count("reflectors") >= 2 and " m @ " in out


def test_decode_counts_every_short_telegram_of_a_file(tmp_path, capsys):
    from reflex_gym.hardware.s300 import encode_telegram

    words = np.arange(100, dtype=np.uint16)
    for count in (1, 3):
        rec = tmp_path / f"short{count}.bin"
        rec.write_bytes(b"".join(encode_telegram(words, scan_number=k) for k in range(count)))
        capsys.readouterr()
        assert main(["s300", "decode", str(rec)]) == 0
        out = capsys.readouterr().out.strip().splitlines()
        assert out[-1].startswith(f"{count} telegrams, 0 CRC failures, 0 skipped bytes")
        assert sum(line.startswith("scan ") and "beams 100" in line for line in out) == count


def test_decode_reads_an_endless_device_as_a_stream_with_progress():
    proc = subprocess.Popen(
        [sys.executable, "-m", "reflex_gym.apps", "s300", "decode", "/dev/zero"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stderr.readline()  # the first progress line, about a second in
        assert line.startswith("decode: ") and "MB read" in line
        read_mb = float(line.split()[1])
        with open(f"/proc/{proc.pid}/status") as f:
            rss_kb = next(int(x.split()[1]) for x in f if x.startswith("VmRSS"))
        assert rss_kb < 400_000  # constant memory: it does not read the whole "file" first
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "interrupted at byte" in err
    last = out.strip().splitlines()[-1]
    assert last.startswith("0 telegrams, 0 CRC failures,") and "Traceback" not in err
    skipped, total = int(last.split()[5]), int(last.split()[-1])
    # every byte read was skipped, at least as many as the progress line had counted (how
    # many depends on the host's speed: a busy one read 0.9 MB in the first second)
    assert skipped == total >= read_mb * 1e6 - 0.05e6 and total > 0
