"""The USB-1208FS HID report protocol: command codes, request encoders, reply decoders.

Pure Python: no hidapi, no ROS, no I/O. The backend (``usb1208fs.py``) moves these bytes;
this module only knows what they mean. Facts from the project's protocol notes
(``shared/daq/usb-1208fs-hid-protocol.md``, which cite Jasper's Linux drivers, Psychtoolbox,
HIDAPI and the kernel); no hardware was available, so where a real device disagrees, the
device is right.

Device and transport
    * Measurement Computing USB-1208FS (also PMD-1208FS), USB id ``09db:0082``. It shows up as
      four HID interfaces sharing one serial number; every command used here goes through
      **interface 0**, which must be picked by ``interface_number``, not by list position.
    * A command is an output report whose first byte is the command code, which is also the
      HID report ID. ``hid.write()`` gets exactly those bytes: never a leading 0x00.
    * A reply is an input report on interface 0 whose first byte is the same code. Read
      replies with ``read()``; the device stalls GET_REPORT, so never ``get_input_report()``.
    * Linux hidraw refuses writes shorter than 2 bytes, so one-byte commands are padded with
      a zero (:data:`MIN_REPORT_LENGTH`). That the device tolerates the pad byte is
      UNCONFIRMED for all but DIn; it is very likely (the firmware reads what it needs).
    * Multi-byte values are little-endian.

Analog output (command 0x14, ``14 chan lo hi``, no reply)
    Channel 0 or 1. A 12-bit count 0..4095 is sent left-shifted by 4 in a 16-bit word
    (``lo = (c << 4) & 0xF0``, ``hi = c >> 4``); the DAC ignores the low 4 bits. With the
    4.096 V reference one count is 1.000 mV, so the counts span ``facts.DAQ_OUTPUT_RANGE``.

Analog input (command 0x10, ``10 chan range``, reply ``10 lo hi``)
    * Differential: channel byte 0..3 = pairs CH0-1, CH2-3, CH4-5, CH6-7; 4..7 = the same
      pairs with the polarity reversed. Range byte 0..7 = +-20, 10, 5, 4, 2.5, 2, 1.25, 1 V.
      The reply word is a two's-complement 16-bit value holding a left-justified 12-bit
      count: counts = signed16 >> 4 (-2048..2047), volts = counts * FS / 2047.
    * Single-ended +-10 V: channel byte 8 + ch (ch 0..7) with range byte 0; other ranges
      saturate. The reply word is read unsigned: above 0x7FF0 (this includes 0x8000..0xFFFF)
      is -2048 counts, above 0x7FE0 is +2047, otherwise ((raw >> 3) & 0xFFF) - 2048; then
      volts = counts * 10 / 2047. Whether the 1208FS resolves 12 or 11 bits single-ended is
      UNCONFIRMED (MCC states 11 bits for the -Plus model); the conversion is the same.
    * Volts are clamped to +-FS here: -2048 counts is the ADC's "at or below -FS" code.
    * No source applies the device's stored calibration to single readings; neither do we
      (the coefficient format is UNCONFIRMED).

Status (command 0x44, reply ``44 lo hi``)
    Bit 0 sync master, bit 1 trigger on rising edge, 0x8000 program-memory update mode. Bits
    2 and 3 (gated sync, calibration memory unlocked) are UNCONFIRMED for the 1208FS.

Also UNCONFIRMED: the endpoint layout (which is why writes go through ``hid.write()``, which
falls back to SET_REPORT by itself), the input report size (replies may be padded: decoders
read only the bytes they need), and the single-sample AIn round-trip time (a few ms).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from pt326_sim.facts import DAQ_OUTPUT_COUNTS

VENDOR_ID = 0x09DB
PRODUCT_ID = 0x0082
DEVICE_ID_TEXT = "09db:0082"
#: The interface that takes every command and carries every reply.
COMMAND_INTERFACE = 0
#: Interfaces per box (0 = commands and replies, 1..3 = scan data).
INTERFACES_PER_BOX = 4
#: Buffer length for ``read()``: the longest report plus its ID byte fits; longer is cut.
READ_LENGTH = 64
#: Linux hidraw rejects shorter writes with EINVAL ("passed too short report").
MIN_REPORT_LENGTH = 2


class ProtocolError(ValueError):
    """A reply that does not decode (too short, wrong command)."""


class Command(enum.IntEnum):
    """Command codes (= HID report IDs). Firmware and serial programming codes are left out
    on purpose (0x50-0x55): nothing here should ever send them."""

    DIGITAL_CONFIG = 0x01
    DIGITAL_IN = 0x03
    DIGITAL_OUT = 0x04
    ANALOG_IN = 0x10
    ANALOG_IN_SCAN = 0x11
    ANALOG_IN_STOP = 0x12
    ANALOG_IN_LOAD_QUEUE = 0x13
    ANALOG_OUT = 0x14
    ANALOG_OUT_SCAN = 0x15
    ANALOG_OUT_STOP = 0x16
    COUNTER_INIT = 0x20
    COUNTER_IN = 0x21
    MEMORY_READ = 0x30
    MEMORY_WRITE = 0x31
    BLINK_LED = 0x40
    RESET = 0x41
    SET_TRIGGER = 0x42
    SET_SYNC = 0x43
    GET_STATUS = 0x44
    SET_CALIBRATION_PIN = 0x45
    GET_ALL = 0x46


def pad_report(request: Sequence[int]) -> bytes:
    """``request`` as bytes, zero-padded to :data:`MIN_REPORT_LENGTH` for hidraw."""
    data = bytes(request)
    return data + bytes(max(0, MIN_REPORT_LENGTH - len(data)))


def reply_matches(report: Sequence[int], command: int) -> bool:
    """True if ``report`` (one input report, ID byte first) answers ``command``."""
    return len(report) > 0 and report[0] == int(command)


# ---- analog output ---------------------------------------------------------------------------
AOUT_CHANNELS = (0, 1)
AOUT_MAX_COUNTS = DAQ_OUTPUT_COUNTS
AOUT_REFERENCE_VOLTS = 4.096
AOUT_VOLTS_PER_COUNT = AOUT_REFERENCE_VOLTS / 4096  # 1.000 mV
AOUT_MAX_VOLTS = AOUT_MAX_COUNTS * AOUT_VOLTS_PER_COUNT  # facts.DAQ_OUTPUT_RANGE[1]


def aout_counts(volts: float) -> int:
    """DAQ output volts -> DAC counts 0..4095, rounded half up and clamped to the range.

    A non-finite value (NaN, +-inf) is refused with ValueError: it is a bug upstream, and
    clamping it would pick a heater power nobody asked for.
    """
    v = float(volts)
    if not math.isfinite(v):
        raise ValueError(f"analog output volts must be finite, got {volts!r}")
    counts = math.floor(v / AOUT_VOLTS_PER_COUNT + 0.5)
    return min(max(counts, 0), AOUT_MAX_COUNTS)


def aout_volts(counts: int) -> float:
    """DAC counts -> the volts the DAQ puts out."""
    return int(counts) * AOUT_VOLTS_PER_COUNT


def check_aout_channel(channel: int) -> int:
    if isinstance(channel, bool) or int(channel) != channel or channel not in AOUT_CHANNELS:
        raise ValueError(f"analog output channel must be 0 or 1, got {channel!r}")
    return int(channel)


def aout_request(channel: int, counts: int) -> bytes:
    """``14 chan lo hi`` with the count left-shifted by 4 (the DAC's 16-bit word)."""
    channel = check_aout_channel(channel)
    if isinstance(counts, bool) or int(counts) != counts or not 0 <= counts <= AOUT_MAX_COUNTS:
        raise ValueError(f"analog output counts must be an integer 0..4095, got {counts!r}")
    word = int(counts) << 4
    return bytes([Command.ANALOG_OUT, channel, word & 0xF0, (word >> 8) & 0xFF])


# ---- analog input ----------------------------------------------------------------------------
ADC_MIN_COUNTS = -2048
ADC_MAX_COUNTS = 2047
AIN_CHANNELS = range(8)


@dataclass(frozen=True)
class InputRange:
    """One analog-input range: the range byte sent, its full scale, and the wiring mode."""

    name: str
    code: int  # the range byte of the AIn request
    full_scale: float  # volts at +2047 counts
    single_ended: bool

    @property
    def description(self) -> str:
        mode = "single-ended" if self.single_ended else "differential"
        return f"{mode} +-{self.full_scale:g} V"


INPUT_RANGES: dict[str, InputRange] = {r.name: r for r in (
    InputRange("differential_20v", 0, 20.0, False),
    InputRange("differential_10v", 1, 10.0, False),
    InputRange("differential_5v", 2, 5.0, False),
    InputRange("differential_4v", 3, 4.0, False),
    InputRange("differential_2.5v", 4, 2.5, False),
    InputRange("differential_2v", 5, 2.0, False),
    InputRange("differential_1.25v", 6, 1.25, False),
    InputRange("differential_1v", 7, 1.0, False),
    InputRange("single_ended_10v", 0, 10.0, True),  # range byte 0 with channel byte 8 + ch
)}
DEFAULT_INPUT_RANGE = "differential_10v"


def input_range(name: str) -> InputRange:
    """The range called ``name`` (case-insensitive); ValueError listing the valid names."""
    key = str(name).strip().lower()
    if key not in INPUT_RANGES:
        raise ValueError(f"unknown analog-input range {name!r}; choose one of: "
                         f"{', '.join(INPUT_RANGES)}")
    return INPUT_RANGES[key]


def ain_channel_byte(channel: int, rng: InputRange) -> int:
    """The channel byte for ``channel`` in ``rng``'s mode.

    Differential: 0..3 = pairs CH0-1 .. CH6-7, 4..7 = the same pairs reversed. Single-ended:
    CH0..CH7 -> 8..15.
    """
    if isinstance(channel, bool) or int(channel) != channel or channel not in AIN_CHANNELS:
        what = ("CH0..CH7" if rng.single_ended
                else "a pair 0..3 (CH0-1 .. CH6-7) or 4..7 (the same pairs reversed)")
        raise ValueError(f"analog input channel must be 0..7 ({what}), got {channel!r}")
    return 8 + int(channel) if rng.single_ended else int(channel)


def ain_request(channel: int, rng: InputRange) -> bytes:
    """``10 chan range``: one analog-input sample."""
    return bytes([Command.ANALOG_IN, ain_channel_byte(channel, rng), rng.code])


def reply_word(report: Sequence[int], command: int) -> int:
    """The little-endian 16-bit word in bytes 1-2 of a reply to ``command``."""
    if not reply_matches(report, command):
        got = f"0x{report[0]:02x}" if len(report) else "an empty report"
        raise ProtocolError(f"expected a reply to command 0x{int(command):02x}, got {got}")
    if len(report) < 3:
        raise ProtocolError(f"reply to command 0x{int(command):02x} is {len(report)} bytes "
                            "long; it needs 3")
    return (report[1] & 0xFF) | ((report[2] & 0xFF) << 8)


def differential_counts(raw: int) -> int:
    """Reply word of a differential AIn -> signed 12-bit counts (-2048..2047).

    The word is two's complement with the 12 bits left-justified; an arithmetic shift drops
    the 4 low bits (which the device sends as zeros).
    """
    signed = raw - 0x10000 if raw & 0x8000 else raw
    return signed >> 4


def single_ended_counts(raw: int) -> int:
    """Reply word of a single-ended AIn -> counts (-2048..2047), with the documented clamps."""
    if raw > 0x7FF0:  # includes 0x8000..0xFFFF: below the range
        return ADC_MIN_COUNTS
    if raw > 0x7FE0:
        return ADC_MAX_COUNTS
    return ((raw >> 3) & 0xFFF) - 2048


def counts_to_volts(counts: int, rng: InputRange) -> float:
    """ADC counts -> volts at the DAQ's input pins, clamped to +-full scale."""
    volts = counts * rng.full_scale / ADC_MAX_COUNTS
    return min(max(volts, -rng.full_scale), rng.full_scale)


@dataclass(frozen=True)
class AnalogInputReading:
    counts: int
    volts: float  # at the DAQ's input, clamped to +-full scale
    saturated: bool  # at the end of the ADC's range: the true value may lie beyond it


def decode_ain_reply(report: Sequence[int], rng: InputRange) -> AnalogInputReading:
    """One AIn reply (``10 lo hi``, maybe padded) -> counts and volts for range ``rng``."""
    raw = reply_word(report, Command.ANALOG_IN)
    counts = single_ended_counts(raw) if rng.single_ended else differential_counts(raw)
    return AnalogInputReading(counts, counts_to_volts(counts, rng),
                              counts in (ADC_MIN_COUNTS, ADC_MAX_COUNTS))


# ---- LED, status -----------------------------------------------------------------------------
def blink_led_request() -> bytes:
    """``40`` padded to 2 bytes: the LED blinks a few times; no reply."""
    return pad_report([Command.BLINK_LED])


def get_status_request() -> bytes:
    """``44`` padded to 2 bytes; the reply is ``44 lo hi``."""
    return pad_report([Command.GET_STATUS])


@dataclass(frozen=True)
class DeviceStatus:
    word: int
    sync_master: bool  # bit 0
    trigger_rising: bool  # bit 1
    program_update_mode: bool  # 0x8000: firmware update mode; the box will not sample


def decode_status_reply(report: Sequence[int]) -> DeviceStatus:
    word = reply_word(report, Command.GET_STATUS)
    return DeviceStatus(word, bool(word & 0x1), bool(word & 0x2), bool(word & 0x8000))
