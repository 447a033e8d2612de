"""The Octasonic breakout's sonar readings as REP 117 ranges, surviving SPI trouble (no ROS).

The protocol is the PyPI `octasonic` library's (v1.1): one SPI byte per request, the command
in the high nibble and the parameter (channel, count, ...) in the low nibble; the reply
comes back during the next byte, which the library sends as 0x00. The library opens
bus 0 at a hard-coded 600 Hz and imports spidev when it is imported, so `OctasonicBoard`
speaks the same protocol itself on an SPI device that we open with the bus, device and
speed of our parameters: the fake devices need no hardware library at all, the real car
only spidev.

What the firmware's readings mean (andygrove/octasonic-firmware): integer centimetres;
`max_distance` (255 at power-up) when the echo did not come back in time (nothing within
range); 0 when the echo line never rose (sensor missing or broken) and also before the
first measurement after power-up. Readings above max_distance cannot happen.
"""
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from qpicar_ros.core.layout import SONAR_MIN_RANGE

ZERO_MEANS = ("invalid", "too_close")  # raw 0 -> NaN, or -inf
MAX_MEANS = ("no_echo", "max_range")  # raw max_distance -> +inf, or max_range itself
# The library's command codes (octasonic/octasonic.py), high nibble of the request byte.
CMD_NO_COMMAND, CMD_GET_PROTOCOL_VERSION, CMD_SET_SENSOR_COUNT, CMD_GET_SENSOR_COUNT = 0x0, 0x1, 0x2, 0x3
CMD_GET_SENSOR_READING, CMD_SET_INTERVAL, CMD_TOGGLE_LED, CMD_SET_MAX_DISTANCE = 0x4, 0x5, 0x6, 0x7
CMD_GET_MAX_DISTANCE, CMD_GET_FIRMWARE_VERSION_MAJOR, CMD_GET_FIRMWARE_VERSION_MINOR = 0x8, 0x9, 0xA


class OctasonicBoard:
    """The `octasonic` library's protocol (and method names) on an SPI device opened by the caller."""

    def __init__(self, spi):
        self.spi = spi
        self.send(CMD_NO_COMMAND, 0x00)  # as the library does: prime the reply register, ignore the answer

    def send(self, cmd: int, param: int) -> int:
        """One request byte, then a no-command byte during which the reply comes back."""
        self.spi.xfer([(cmd << 4) | param])
        return self.spi.xfer([CMD_NO_COMMAND])[0]

    def get_protocol_version(self) -> int:
        return self.send(CMD_GET_PROTOCOL_VERSION, 0x00)

    def get_firmware_version(self) -> str:  # protocol version 2
        return f"{self.send(CMD_GET_FIRMWARE_VERSION_MAJOR, 0)}.{self.send(CMD_GET_FIRMWARE_VERSION_MINOR, 0)}"

    def set_sensor_count(self, count: int) -> None:
        self.send(CMD_SET_SENSOR_COUNT, count)

    def get_sensor_count(self) -> int:
        return self.send(CMD_GET_SENSOR_COUNT, 0x00)

    def get_sensor_reading(self, index: int) -> int:
        return self.send(CMD_GET_SENSOR_READING, index)

    def toggle_led(self) -> None:
        self.send(CMD_TOGGLE_LED, 0x00)

    def set_max_distance(self, max_distance: int) -> None:
        self.send(CMD_SET_MAX_DISTANCE, max_distance)

    def get_max_distance(self) -> int:
        return self.send(CMD_GET_MAX_DISTANCE, 0x00)

    def set_interval(self, interval: int) -> None:
        self.send(CMD_SET_INTERVAL, interval)

    def close(self) -> None:
        self.spi.close()


def open_board(spi_factory: Callable[[], object], bus: int, device: int, speed_hz: int, sensor_count: int,
               interval: float, max_distance_cm: int) -> OctasonicBoard:
    """Open SPI bus.device, check that a board answers and configure it; raises OSError when none does."""
    spi = spi_factory()
    spi.open(bus, device)
    try:
        spi.mode = 0b00
        spi.max_speed_hz = speed_hz
        board = OctasonicBoard(spi)
        version = board.get_protocol_version()
        if version not in (1, 2):  # a floating MISO reads 0x00 or 0xFF
            raise OSError(f"no Octasonic board answers on SPI {bus}.{device} (protocol version reply {version})")
        board.set_sensor_count(sensor_count)
        board.set_interval(round(interval / 0.01))  # in units of 10 ms
        if max_distance_cm != 255:  # the power-up value is 255; others are multiples of 16
            board.set_max_distance(max_distance_cm // 16 - 1)
        return board
    except BaseException:
        spi.close()
        raise


def valid_board_max_distance(max_distance_cm: int) -> bool:
    """255 (power-up) or a multiple of 16 in 16..240 (256 would wrap to 0 in the one-byte reply)."""
    return max_distance_cm == 255 or (16 <= max_distance_cm <= 240 and max_distance_cm % 16 == 0)


@dataclass(frozen=True)
class RangeConversion:
    """Raw integer centimetres -> REP 117 metres."""

    min_range: float = SONAR_MIN_RANGE  # m; smaller non-zero readings are -inf (too close)
    max_distance_cm: int = 255  # the board's max_distance: this reading means "no echo"
    zero_means: str = "invalid"
    max_means: str = "no_echo"

    def __post_init__(self):
        if self.zero_means not in ZERO_MEANS or self.max_means not in MAX_MEANS:
            raise ValueError(f"zero_means must be one of {ZERO_MEANS}, max_means one of {MAX_MEANS}")

    @property
    def max_range(self) -> float:
        return self.max_distance_cm / 100.0

    def possible(self, raw) -> bool:
        return isinstance(raw, int) and 0 <= raw <= self.max_distance_cm

    def to_range(self, raw: int) -> float:
        if raw == 0:
            return math.nan if self.zero_means == "invalid" else -math.inf
        if raw >= self.max_distance_cm:
            return math.inf if self.max_means == "no_echo" else self.max_range
        metres = raw / 100.0
        return -math.inf if metres < self.min_range else metres


class SonarPoller:
    """Reads the mapped channels of one board each poll, retrying, backing off and reopening on errors.

    A reading that fails every attempt (SPI error, impossible value) is left out of
    the poll's result, so its topic goes silent and the discretiser stops the car on
    the stale sensor. After a poll in which a read failed the poller waits before the
    next attempt, doubling the wait up to `max_backoff`; when no read succeeds the
    board is closed and reopened on the next attempt.
    """

    def __init__(self, open_board: Callable[[], OctasonicBoard], channels: Mapping[str, int],
                 conversion: RangeConversion, retries: int = 2, min_backoff: float = 0.1, max_backoff: float = 2.0):
        self.open_board = open_board
        self.channels = dict(channels)
        self.conversion = conversion
        self.retries = retries
        self.min_backoff = min_backoff
        self.max_backoff = max_backoff
        self.board = None
        self.backoff = 0.0
        self.next_attempt = -math.inf
        self.last_raw: dict[str, int] = {}  # raw cm of the last poll's successful reads
        self.read_stamps: dict = {}  # clock() just after each successful read of the last poll
        self.last_error = ""
        self.polls = self.spi_errors = self.impossible_readings = self.failed_reads = self.opens = 0

    def poll(self, now: float, clock: Callable[[], object] | None = None) -> dict[str, float]:
        """REP 117 ranges (m) of the channels read successfully now; {} while backing off.

        The channels are read one after the other; with a `clock`, `read_stamps[name]` is its time just after
        that channel's reading came back (the node stamps each Range with it)."""
        self.read_stamps = {}
        if now < self.next_attempt:
            return {}
        self.polls += 1
        if self.board is None and not self._open():
            self._back_off(now)
            return {}
        ranges, self.last_raw = {}, {}
        for name, channel in self.channels.items():
            raw = self._read(channel)
            if raw is None:
                self.failed_reads += 1
            else:
                if clock is not None:
                    self.read_stamps[name] = clock()
                self.last_raw[name] = raw
                ranges[name] = self.conversion.to_range(raw)
        if len(ranges) == len(self.channels):
            self.backoff = 0.0
        else:
            if not ranges:
                self.close()  # nothing got through: start again from a fresh open
            self._back_off(now)
        return ranges

    def close(self) -> None:
        board, self.board = self.board, None
        if board is not None:
            try:
                board.close()
            except Exception as exc:  # closing a broken device must not stop anything else
                self.last_error = f"close: {exc}"

    @property
    def healthy(self) -> bool:
        return self.board is not None and self.backoff == 0.0

    def _open(self) -> bool:
        try:
            self.board = self.open_board()
            self.opens += 1
            return True
        except Exception as exc:
            self.spi_errors += 1
            self.last_error = f"open: {exc}"
            return False

    def _read(self, channel: int) -> int | None:
        for _ in range(1 + self.retries):
            try:
                raw = self.board.get_sensor_reading(channel)
            except Exception as exc:  # spidev raises OSError; a short reply IndexError
                self.spi_errors += 1
                self.last_error = f"channel {channel}: {exc!r}"
                continue
            if self.conversion.possible(raw):
                return raw
            self.impossible_readings += 1
            self.last_error = f"channel {channel}: impossible reading {raw!r}"
        return None

    def _back_off(self, now: float) -> None:
        self.backoff = min(self.max_backoff, max(self.min_backoff, 2.0 * self.backoff))
        self.next_attempt = now + self.backoff
