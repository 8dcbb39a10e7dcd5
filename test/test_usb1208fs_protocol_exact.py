"""The USB-1208FS protocol module, exactly: the error messages a user reads word for word,
bool channels refused, each status bit on its own, the pad length, and the replies that do
or do not match (written against the survivors of ``make mutation``)."""

from __future__ import annotations

import re

import pytest

from pt326_driver.bench.backends import usb1208fs_protocol as proto

SINGLE_ENDED = proto.INPUT_RANGES["single_ended_10v"]
DIFFERENTIAL = proto.INPUT_RANGES["differential_10v"]


def raises_exactly(error, message, call, *args):
    with pytest.raises(error) as caught:
        call(*args)
    assert str(caught.value) == message
    return caught.value


# ---- channels: bools and the messages --------------------------------------------------------
@pytest.mark.parametrize("channel", [True, False])
def test_a_bool_is_not_an_output_channel(channel):
    raises_exactly(ValueError, f"analog output channel must be 0 or 1, got {channel!r}",
                   proto.check_aout_channel, channel)
    with pytest.raises(ValueError):
        proto.aout_request(channel, 0)


@pytest.mark.parametrize("rng", [SINGLE_ENDED, DIFFERENTIAL], ids=lambda r: r.name)
@pytest.mark.parametrize("channel", [True, False])
def test_a_bool_is_not_an_input_channel(channel, rng):
    with pytest.raises(ValueError, match="analog input channel must be 0..7"):
        proto.ain_channel_byte(channel, rng)


def test_the_input_channel_message_names_the_mode_s_channels():
    raises_exactly(ValueError, "analog input channel must be 0..7 (CH0..CH7), got 8",
                   proto.ain_channel_byte, 8, SINGLE_ENDED)
    raises_exactly(ValueError, "analog input channel must be 0..7 (a pair 0..3 (CH0-1 .. CH6-7) "
                   "or 4..7 (the same pairs reversed)), got 8",
                   proto.ain_channel_byte, 8, DIFFERENTIAL)


def test_the_output_counts_message():
    raises_exactly(ValueError, "analog output counts must be an integer 0..4095, got 4096",
                   proto.aout_request, 0, 4096)


def test_the_unknown_range_message_lists_every_range_comma_separated():
    names = ", ".join(proto.INPUT_RANGES)
    assert names.startswith("differential_20v, differential_10v, ")
    raises_exactly(ValueError, f"unknown analog-input range 'bipolar'; choose one of: {names}",
                   proto.input_range, "bipolar")


# ---- replies -----------------------------------------------------------------------------------
def test_an_empty_report_matches_nothing_and_a_one_byte_report_matches_its_command():
    assert proto.reply_matches(b"", proto.Command.ANALOG_IN) is False
    assert proto.reply_matches([], proto.Command.GET_STATUS) is False
    assert proto.reply_matches(b"\x44", proto.Command.GET_STATUS) is True
    assert proto.reply_matches(b"\x10", proto.Command.GET_STATUS) is False


def test_the_reply_error_messages():
    raises_exactly(proto.ProtocolError, "expected a reply to command 0x10, got an empty report",
                   proto.reply_word, b"", proto.Command.ANALOG_IN)
    # the first byte is named, not the second
    raises_exactly(proto.ProtocolError, "expected a reply to command 0x10, got 0x44",
                   proto.reply_word, b"\x44\x10\x00", proto.Command.ANALOG_IN)
    raises_exactly(proto.ProtocolError, "expected a reply to command 0x44, got 0x0a",
                   proto.reply_word, [0x0A], proto.Command.GET_STATUS)
    raises_exactly(proto.ProtocolError, "reply to command 0x44 is 2 bytes long; it needs 3",
                   proto.reply_word, b"\x44\x01", proto.Command.GET_STATUS)
    raises_exactly(proto.ProtocolError, "reply to command 0x10 is 1 bytes long; it needs 3",
                   proto.reply_word, b"\x10", proto.Command.ANALOG_IN)


# ---- status bits, one at a time ----------------------------------------------------------------
@pytest.mark.parametrize("word,flags", [
    (0x0000, (False, False, False)),
    (0x0001, (True, False, False)),
    (0x0002, (False, True, False)),
    (0x0003, (True, True, False)),
    (0x8000, (False, False, True)),
    (0x8001, (True, False, True)),
    (0x7FFC, (False, False, False)),  # every other bit set: none of the three flags
])
def test_each_status_bit_is_read_on_its_own(word, flags):
    status = proto.decode_status_reply(bytes([0x44, word & 0xFF, word >> 8]))
    assert (status.word, status.sync_master, status.trigger_rising,
            status.program_update_mode) == (word, *flags)


# ---- conversions and padding ---------------------------------------------------------------------
@pytest.mark.parametrize("raw,counts", [(0x0011, 1), (0x0001, 0), (0x7FF1, 2047), (0x8001, -2048),
                                        (0xFFF1, -1)])
def test_odd_differential_words_keep_their_sign(raw, counts):
    assert proto.differential_counts(raw) == counts


@pytest.mark.parametrize("request_,padded", [
    ([], b"\x00\x00"), ([0x40], b"\x40\x00"), ([0x44, 0x01], b"\x44\x01"),
    ([0x10, 0x01, 0x01], b"\x10\x01\x01"),
])
def test_pad_report_pads_only_short_reports(request_, padded):
    assert proto.pad_report(request_) == padded


def test_the_requests_bytes():
    assert proto.get_status_request() == b"\x44\x00"
    assert proto.blink_led_request() == b"\x40\x00"
    assert proto.aout_request(1, 4095) == bytes([0x14, 1, 0xF0, 0xFF])
    assert proto.ain_request(7, SINGLE_ENDED) == b"\x10\x0f\x00"
    assert re.fullmatch(r"differential \+-10 V", DIFFERENTIAL.description)
