"""Which states the agent answers around a recovery (no ROS; the tick protocol of msg_notes/topics.md).

Three inputs come from two nodes, in any order: the crash flag of a state
(discretiser), `recovery/active` (a latched Bool) and `recovery/end` (stamped
with the last sonar set recovery commanded; both from the recovery node). The
agent is silent from a crash state or `recovery/active=true` until
`recovery/end`, and then answers only states sensed after that stamp: the
states of ticks recovery already commanded would be a second command.

A message that never comes must not silence the car for ever: after a crash
state with no `recovery/active=true` (no recovery node running), or after
`recovery/active=false` with no `recovery/end` (a recovery node restarted
mid-recovery), the agent resumes after `grace` states and counts it.
"""
from collections import deque


class RecoveryGate:
    def __init__(self, grace: int = 8):
        self.grace = grace
        self.recovering = False
        self.confirmed = False  # recovery/active=true seen for this recovery
        self.answered_until_ns: int | None = None
        self.states_answered_by_recovery = 0  # states dropped because recovery commanded their tick
        self.fallbacks = 0  # recoveries ended by the grace count, not by recovery/end
        self._waiting: int | None = None  # states since a message that should have come, or None
        self.trail = deque(maxlen=32)  # the latest inputs, for the log line of a fallback

    def on_crash_state(self) -> None:
        self.trail.append("crash")
        self.recovering = True
        if not self.confirmed and self._waiting is None:
            self._waiting = 0

    def on_active(self, active: bool) -> None:
        self.trail.append(f"active={active}")
        if active:
            self.recovering = self.confirmed = True
            self._waiting = None
        elif self.recovering:
            self._waiting = 0  # recovery/end should follow at once

    def on_end(self, stamp_ns: int) -> None:
        self.trail.append(f"end@{stamp_ns * 1e-9:.2f}")
        self.recovering = self.confirmed = False
        self._waiting = None
        self.answered_until_ns = stamp_ns

    def answered(self, stamp_ns: int) -> bool:
        """Whether recovery already commanded the tick of this state; call once per state, crash or not.

        A crash state sensed during the recovery that has ended, read late by a busy agent, is such a
        state too: it must neither start a new recovery nor end an episode.
        """
        self.trail.append(f"state@{stamp_ns * 1e-9:.2f}")
        if self.answered_until_ns is not None:
            if stamp_ns <= self.answered_until_ns:
                self.states_answered_by_recovery += 1
                return True
            self.answered_until_ns = None  # the first state after the end: the rule is done
        if self.recovering and self._waiting is not None:
            self._waiting += 1
            if self._waiting > self.grace:
                self.recovering = self.confirmed = False
                self._waiting = None
                self.fallbacks += 1
        return False
