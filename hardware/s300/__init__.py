"""The SICK S300 over RS-422: telegram codec (pure functions on bytes), stream reader, driver.

``protocol`` decodes and encodes the continuous measured-data telegram (docs/architecture.md, section 5);
``stream`` finds telegrams in an arbitrary byte stream; ``driver`` reads a pyserial port in a
thread and implements :class:`reflex_gym.backend.Lidar`; ``emulator`` produces the byte
stream of a simulated S300.
"""

from reflex_gym.hardware.s300.protocol import (
    PROTOCOL_1_02,
    PROTOCOL_1_03,
    SIZE_FROM_BYTE_4,
    SIZE_FROM_BYTE_8,
    SIZE_FROM_BYTE_12,
    TELEGRAM_BYTES_541,
    MeasuredDataTelegram,
    TelegramError,
    crc16_ccitt_false,
    decode_telegram,
    encode_telegram,
)
from reflex_gym.hardware.s300.stream import StreamStats, TelegramStream

__all__ = [
    "PROTOCOL_1_02",
    "PROTOCOL_1_03",
    "SIZE_FROM_BYTE_4",
    "SIZE_FROM_BYTE_8",
    "SIZE_FROM_BYTE_12",
    "TELEGRAM_BYTES_541",
    "MeasuredDataTelegram",
    "StreamStats",
    "TelegramError",
    "TelegramStream",
    "crc16_ccitt_false",
    "decode_telegram",
    "encode_telegram",
]
