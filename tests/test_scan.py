import numpy as np
import pytest

from reflex_gym.scan import (
    S300_ANGLES_RAD,
    S300_NUM_BEAMS,
    STANDBY_WORD,
    Scan,
    ScanFormatError,
)


def test_beam_geometry_matches_s300():
    assert S300_NUM_BEAMS == 541
    assert np.degrees(S300_ANGLES_RAD[0]) == pytest.approx(-135.0)
    assert np.degrees(S300_ANGLES_RAD[-1]) == pytest.approx(135.0)
    assert np.degrees(S300_ANGLES_RAD[270]) == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(np.degrees(np.diff(S300_ANGLES_RAD)), 0.5)


def test_thesis_example_word_e8_23_is_reflector_at_1000_cm():
    scan = Scan.from_bytes(b"\xe8\x23" * 541)
    assert np.all(scan.ranges_m == 10.0)
    assert scan.reflector.all()
    assert not scan.protective_field.any() and not scan.warning_field.any()
    assert scan.to_bytes() == b"\xe8\x23" * 541


def test_every_possible_word_round_trips_exactly():
    words = np.arange(65536, dtype=np.uint32)
    words = np.concatenate([words, np.zeros(541 - 65536 % 541, dtype=np.uint32)])
    for chunk in words.reshape(-1, 541):
        chunk = chunk.astype(np.uint16)
        assert np.array_equal(Scan.from_words(chunk).to_words(), chunk)


def test_field_bits_and_no_return_code():
    w = np.zeros(541, dtype=np.uint16)
    w[0] = 0x1FFF  # no return
    w[1] = 0x4000 | 250  # protective field, 2.5 m
    w[2] = 0x8000 | 0x2000 | 7  # warning field + reflector, 7 cm
    s = Scan.from_words(w)
    assert np.isinf(s.ranges_m[0]) and not s.valid()[0]
    assert s.protective_field[1] and s.ranges_m[1] == 2.5
    assert s.warning_field[2] and s.reflector[2] and s.ranges_m[2] == 0.07
    assert s.to_words()[0] == 0x1FFF


def test_standby_pattern():
    s = Scan.from_words(np.full(541, STANDBY_WORD, dtype=np.uint16))
    assert s.is_standby
    assert not Scan(np.ones(541), np.zeros(541, bool)).is_standby


def test_ranges_encode_to_whole_centimetres():
    r = np.full(541, 1.234)
    r[5] = np.inf
    s = Scan(r, np.zeros(541, bool))
    w = s.to_words()
    assert w[0] == 123 and w[5] == 0x1FFF


@pytest.mark.parametrize(
    ("ranges", "message"),
    [
        (np.ones(540), "shape"),
        (np.full(541, np.nan), "NaN at beam 0"),
        (np.full(541, -1.0), "negative"),
        (np.full(541, 90.0), "13 bits"),
    ],
)
def test_bad_scans_are_refused(ranges, message):
    with pytest.raises(ScanFormatError, match=message):
        Scan(ranges, np.zeros(len(ranges), bool))


def test_bad_word_input_is_refused():
    with pytest.raises(ScanFormatError, match="541"):
        Scan.from_words(np.zeros(10, np.uint16))
    with pytest.raises(ScanFormatError, match="1082 bytes"):
        Scan.from_bytes(b"\x00" * 1081)


def test_scan_is_immutable():
    s = Scan(np.ones(541), np.zeros(541, bool))
    with pytest.raises(ValueError):
        s.ranges_m[0] = 5.0


def test_trusted_scans_equal_validated_ones():
    from reflex_gym.geometry import Pose2D
    from reflex_gym.sim.s300 import SimulatedS300

    from .helpers import square_room

    s = SimulatedS300(square_room(), seed=0).scan_at(Pose2D(0.1, 0.2, 0.3))
    v = Scan(s.ranges_m, s.reflector, s.timestamp_s, s.scan_number)
    assert v == s and v.to_bytes() == s.to_bytes()
    assert not s.ranges_m.flags.writeable and not s.protective_field.any()
