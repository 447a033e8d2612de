"""The PCA9685 16-channel 12-bit PWM chip over I2C, through an smbus2.SMBus (no ROS).

Register map and start-up sequence from the NXP datasheet (and the same sequence as
the SunFounder kit's own PCA9685.py): all outputs off, MODE2 totem-pole, MODE1 with
ALLCALL and the oscillator awake; the prescaler can only be written while the chip
sleeps, so `set_frequency` sleeps it, writes PRE_SCALE, wakes it and restarts PWM.
"""
import time

MODE1, MODE2, PRE_SCALE = 0x00, 0x01, 0xFE
LED0_ON_L = 0x06  # channel n uses LED0_ON_L + 4n .. + 4n + 3 (ON_L, ON_H, OFF_L, OFF_H)
ALL_LED_ON_L = 0xFA
MODE1_RESTART, MODE1_SLEEP, MODE1_ALLCALL = 0x80, 0x10, 0x01
MODE2_OUTDRV = 0x04
FULL_OFF = 0x10  # bit 4 of LEDn_OFF_H: output held low, whatever the counts
OSCILLATOR_HZ = 25_000_000
COUNTS = 4096  # 12-bit counter per PWM period
N_CHANNELS = 16


class ChannelError(ValueError):
    """A PCA9685 channel number that does not exist: a parameter error, so the node refuses to start."""


def check_channel(channel, parameter: str) -> int:
    """`channel` if it is one of the chip's 0..15, else ChannelError naming `parameter` (e.g. motor_pwm_channels)."""
    if isinstance(channel, bool) or not isinstance(channel, int) or not 0 <= channel < N_CHANNELS:
        raise ChannelError(f"{parameter}: PCA9685 channel {channel!r} is not in 0..{N_CHANNELS - 1}")
    return channel


def prescale_for(frequency: float, oscillator: float = OSCILLATOR_HZ) -> int:
    """PRE_SCALE for an output `frequency` (datasheet 7.3.5): round(osc / (4096 f)) - 1, limited to 3..255."""
    prescale = round(oscillator / (COUNTS * frequency)) - 1
    if not 3 <= prescale <= 255:
        raise ValueError(f"PWM frequency {frequency} Hz is outside the PCA9685's range (prescale {prescale})")
    return prescale


class PCA9685:
    def __init__(self, bus, address: int = 0x40, frequency: float = 50.0, oscillator: float = OSCILLATOR_HZ):
        self.bus = bus
        self.address = address
        self.oscillator = oscillator
        self.frequency = frequency  # the frequency asked for; `actual_frequency` is what the prescaler gives
        self.prescale = prescale_for(frequency, oscillator)

    @property
    def actual_frequency(self) -> float:
        return self.oscillator / (COUNTS * (self.prescale + 1))

    def setup(self) -> None:
        """Outputs off, totem-pole outputs, oscillator on, then the PWM frequency."""
        self._write_channel_registers(ALL_LED_ON_L, 0, 0, full_off=True)
        self._write(MODE2, MODE2_OUTDRV)
        self._write(MODE1, MODE1_ALLCALL)
        time.sleep(0.0005)  # the oscillator needs 500 us after leaving sleep
        self.set_frequency(self.frequency)

    def set_frequency(self, frequency: float) -> None:
        self.prescale = prescale_for(frequency, self.oscillator)
        self.frequency = frequency
        awake = self.bus.read_byte_data(self.address, MODE1) & ~(MODE1_RESTART | MODE1_SLEEP) & 0xFF
        self._write(MODE1, awake | MODE1_SLEEP)  # PRE_SCALE is writable only while the chip sleeps
        self._write(PRE_SCALE, self.prescale)
        self._write(MODE1, awake)
        time.sleep(0.0005)
        self._write(MODE1, awake | MODE1_RESTART)  # resume the PWM outputs where they were

    def set_counts(self, channel: int, on: int, off: int) -> None:
        """Output high from count `on` to count `off` of each 4096-count period."""
        check_channel(channel, "channel")
        if not (0 <= on < COUNTS and 0 <= off < COUNTS):
            raise ValueError(f"PWM counts must be in 0..4095, got on={on} off={off}")
        self._write_channel_registers(LED0_ON_L + 4 * channel, on, off)

    def set_pulse(self, channel: int, seconds: float) -> int:
        """A pulse of `seconds` at the start of each period; returns the OFF count written."""
        off = min(COUNTS - 1, max(0, round(seconds * self.actual_frequency * COUNTS)))
        self.set_counts(channel, 0, off)
        return off

    def set_duty(self, channel: int, duty: float) -> int:
        """Duty cycle 0..1 (0 holds the output low); returns the OFF count written."""
        if duty <= 0.0:
            self.set_off(channel)
            return 0
        off = min(COUNTS - 1, round(duty * (COUNTS - 1)))  # 100 % -> 4095, as the kit maps 0..100 %
        self.set_counts(channel, 0, off)
        return off

    def set_off(self, channel: int) -> None:
        self._write_channel_registers(LED0_ON_L + 4 * channel, 0, 0, full_off=True)

    def _write_channel_registers(self, base: int, on: int, off: int, full_off: bool = False) -> None:
        self._write(base, on & 0xFF)
        self._write(base + 1, on >> 8)
        self._write(base + 2, off & 0xFF)
        self._write(base + 3, (off >> 8) | (FULL_OFF if full_off else 0))

    def _write(self, register: int, value: int) -> None:
        self.bus.write_byte_data(self.address, register, value)
