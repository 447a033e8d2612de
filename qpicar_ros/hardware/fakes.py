"""Fake devices at the library boundary: an spidev.SpiDev with the Octasonic firmware behind it, an
smbus2.SMBus with a PCA9685 behind it, and gpiozero.DigitalOutputDevice direction pins.

Used by the tests and by `use_fake_devices:=true` / `qpicar hardware-check --fake`, so the driver can be
tried on a machine without the car, and without any hardware library installed (gpiozero's own MockFactory
would need gpiozero, which the pip route's requirements.txt does not install).
"""
from collections import deque

from qpicar_ros.hardware.pca9685 import LED0_ON_L, MODE1, MODE1_ALLCALL, MODE1_SLEEP


class FakeReadClock:
    """A clock (integer ns, callable) that a FakeOctasonicSpi advances by `read_ns` per channel reading it serves,
    recording when it served each channel: what a test needs to check a reading's stamp against its read time."""

    def __init__(self, start_ns: int = 7_000_000_000, read_ns: int = 1_000_000):
        self.ns, self.read_ns = start_ns, read_ns
        self.reads = []  # (channel, clock time just after its reading), in order

    def __call__(self) -> int:
        return self.ns

    def read(self, channel: int) -> None:
        self.ns += self.read_ns
        self.reads.append((channel, self.ns))


class FakeOctasonicSpi:
    """spidev.SpiDev's interface, answering like the Octasonic firmware's SPI interrupt handler.

    SPI is full duplex: each transferred byte returns what the board loaded into its
    data register after the previous byte, and the board then loads the reply to
    this one. `distances_cm[i]` is what channel i reads.
    """

    PROTOCOL_VERSION = 2

    def __init__(self, distances_cm=None, clock: FakeReadClock | None = None):
        self.distances_cm = list(distances_cm) if distances_cm is not None else [100] * 8
        self.clock = clock  # advanced by each channel reading served
        self.sensor_count = 8
        self.interval = 5
        self.max_distance = 255
        self.register = 0x00  # the AVR's SPDR: the reply to the last byte
        self.sent = []  # every byte the master sent
        self.errors = deque()  # exceptions raised by the next transfers, one each
        self.opened = None
        self.mode = 0
        self.max_speed_hz = 0

    def open(self, bus, device):
        self.opened = (bus, device)

    def close(self):
        self.opened = None

    def xfer(self, data):
        if self.opened is None:
            raise OSError(9, "Bad file descriptor")
        if self.errors:
            raise self.errors.popleft()
        replies = []
        for byte in data:
            replies.append(self.register)
            self.register = self._process(byte)
            self.sent.append(byte)
        return replies

    xfer2 = xfer

    def _process(self, byte):
        command, param = byte >> 4, byte & 0x0F
        if command == 0x0:
            return 0x00
        if command == 0x1:
            return self.PROTOCOL_VERSION
        if command == 0x2:
            if 1 <= param <= 8:
                self.sensor_count = param
            return self.sensor_count
        if command == 0x3:
            return self.sensor_count
        if command == 0x4:
            if self.clock is not None:
                self.clock.read(param)
            return self.distances_cm[param] if param < 8 else 0xFF
        if command == 0x5:
            self.interval = param
            return 0x00
        if command == 0x6:  # toggle LED: the firmware leaves the reply register as it was
            return self.register
        if command == 0x7:
            self.max_distance = 16 * (param + 1)
            return self.register
        if command == 0x8:
            return (self.max_distance // 16 - 1) & 0x0F
        if command in (0x9, 0xA):  # firmware version major, minor (protocol 2): 1.1
            return 0x01
        return 0xFF  # unknown command


class FakeSMBus:
    """smbus2.SMBus's byte interface with PCA9685 registers behind it; records every write."""

    def __init__(self, bus=None):
        self.bus = bus
        self.registers = {}  # (address, register) -> value
        self.writes = []  # (address, register, value) in order
        self.errors = deque()
        self.closed = False

    def write_byte_data(self, i2c_addr, register, value, force=None):
        if self.errors:
            raise self.errors.popleft()
        if not 0 <= value <= 0xFF:
            raise ValueError(f"byte value out of range: {value}")
        self.writes.append((i2c_addr, register, value))
        self.registers[(i2c_addr, register)] = value

    def read_byte_data(self, i2c_addr, register, force=None):
        if self.errors:
            raise self.errors.popleft()
        default = MODE1_SLEEP | MODE1_ALLCALL if register == MODE1 else 0  # PCA9685 power-up MODE1 = 0x11
        return self.registers.get((i2c_addr, register), default)

    def close(self):
        self.closed = True

    def counts(self, address, channel):
        """(on, off, full_off) of a PCA9685 channel as the registers now hold them."""
        base = LED0_ON_L + 4 * channel
        on_l, on_h, off_l, off_h = (self.registers.get((address, base + i), 0) for i in range(4))
        return on_l | (on_h & 0x0F) << 8, off_l | (off_h & 0x0F) << 8, bool(off_h & 0x10)


class FakeOutputPin:
    """What the driver uses of a gpiozero.DigitalOutputDevice: `value` (read and written) and `close()`; like
    gpiozero, a closed pin refuses to be driven."""

    def __init__(self, number: int, initial_value: bool):
        self.number, self.state, self.closed = number, bool(initial_value), False

    @property
    def value(self) -> int:
        return int(self.state)

    @value.setter
    def value(self, level) -> None:
        if self.closed:
            raise RuntimeError(f"GPIO{self.number} is closed")
        self.state = bool(level)

    def close(self) -> None:
        self.closed = True


class FakePins:
    """Makes FakeOutputPins (`pins(number, initial_value)`), one open pin per GPIO number as gpiozero allows;
    `pin(number)` is the last one made on that number."""

    def __init__(self):
        self.made: dict[int, FakeOutputPin] = {}

    def __call__(self, number: int, initial_value: bool) -> FakeOutputPin:
        held = self.made.get(number)
        if held is not None and not held.closed:
            raise RuntimeError(f"GPIO{number} is already in use")
        self.made[number] = FakeOutputPin(number, initial_value)
        return self.made[number]

    def pin(self, number: int) -> FakeOutputPin:
        return self.made[number]
