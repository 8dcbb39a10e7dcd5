"""Which command answers the sample a lock-step driver waits for. Plain Python; no ROS.

``voltage`` and ``actuator_command`` are plain std_msgs/Float64 (no stamp), so answers are
matched by order: delivery is reliable and in order, and the controller answers each sample
once. The driver steps only on the command that brings the answers level with the samples
published; an extra command (a second publisher) or a late answer to an older sample is
written to the heater but does not advance the plant. If the answers fall out of step (a
sample was never answered, e.g. refused upstream) the next timeout re-synchronises.
"""

from __future__ import annotations


class LockstepHandshake:
    def __init__(self) -> None:
        self.published = 0  # samples published
        self.answered = 0  # of those, how many have had their answer
        self.commands_since_sample = 0
        self.missed = 0  # samples the driver moved on from without their answer

    def sample_published(self) -> None:
        self.published += 1
        self.commands_since_sample = 0

    def command_received(self) -> bool:
        """Count one command; True if it answers the newest sample (step now)."""
        self.commands_since_sample += 1
        if self.answered >= self.published:
            return False  # nothing is waiting for an answer: an extra command
        self.answered += 1
        return self.answered == self.published

    def timed_out(self) -> None:
        """The newest sample's answer did not come in time; the driver moves on."""
        self.missed += 1
        if self.commands_since_sample > 0:  # answers came, but for older samples: resync
            self.answered = self.published
