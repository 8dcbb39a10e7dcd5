"""Lock-step answers matched to samples, through late, extra and missing commands."""

from pt326_driver.bench.lockstep import LockstepHandshake


def test_each_answer_steps_once():
    h = LockstepHandshake()
    for _ in range(5):
        h.sample_published()
        assert h.command_received()


def test_a_late_answer_does_not_step_and_the_next_one_does():
    h = LockstepHandshake()
    h.sample_published()  # sample 0: its answer is late
    h.timed_out()
    h.sample_published()  # sample 1
    assert not h.command_received()  # the late answer to sample 0
    assert h.command_received()  # the answer to sample 1: step
    h.sample_published()
    assert h.command_received()  # and in step from then on


def test_an_extra_command_does_not_step():
    h = LockstepHandshake()
    h.sample_published()
    assert h.command_received()
    assert not h.command_received()  # e.g. `ros2 topic pub` on the same topic


def test_a_sample_never_answered_is_resynchronised_at_the_next_timeout():
    h = LockstepHandshake()
    h.sample_published()  # sample 0: never answered
    h.timed_out()
    h.sample_published()  # sample 1
    assert not h.command_received()  # its answer is taken for sample 0's
    h.timed_out()  # resync
    h.sample_published()
    assert h.command_received()
    assert h.missed == 2


def test_after_an_extra_command_the_next_answer_still_steps():
    """An extra command is not counted as an answer in advance (mutation testing: with it
    counted, the next sample's own answer would not step)."""
    h = LockstepHandshake()
    h.sample_published()
    assert h.command_received()
    assert not h.command_received()  # extra
    assert (h.published, h.answered) == (1, 1)
    h.sample_published()
    assert h.command_received()  # the answer to sample 1 steps


def test_a_timeout_before_any_sample_only_counts_a_miss():
    h = LockstepHandshake()
    h.timed_out()
    assert (h.missed, h.published, h.answered) == (1, 0, 0)
    h.sample_published()
    assert h.command_received()
