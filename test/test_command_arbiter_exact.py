"""The command arbiter's state and words exactly (written against the survivors of
``make mutation``): a fresh arbiter is not blocked, the line that ends a block names the one
commander left (or none), and a namespace keeps every character but its trailing slash."""

from pt326_driver.bench.command_arbiter import CommandArbiter, qualified


def test_a_fresh_arbiter_is_not_blocked_and_has_heard_no_one():
    arbiter = CommandArbiter()
    assert arbiter.blocked is False and tuple(arbiter.publishers) == () and arbiter.ignored == 0


def test_the_end_of_a_block_names_the_commander_left():
    arbiter = CommandArbiter()
    arbiter.observe(["/switching_pi", "/rogue"])
    (level, text), = arbiter.observe(["/switching_pi"])
    assert level == "info" and "(/switching_pi)" in text
    assert text.endswith("heater off until its next command")


def test_the_end_of_a_block_with_no_commander_left_says_none():
    arbiter = CommandArbiter()
    arbiter.observe(["/switching_pi", "/rogue"])
    (level, text), = arbiter.observe([])
    assert level == "info" and "(none)" in text and "until its next command" in text


def test_a_namespace_keeps_its_letters_and_loses_its_trailing_slash():
    assert qualified("node", "/benchX/") == "/benchX/node"
    assert qualified("node", "/XX") == "/XX/node"
    assert qualified("node", "/") == "/node"
