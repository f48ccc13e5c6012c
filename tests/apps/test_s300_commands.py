import json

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
