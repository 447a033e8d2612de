"""The agent's view of a recovery: which states it answers, whatever order the messages come in."""
from qpicar_ros.core.recovery_gate import RecoveryGate

T = 250_000_000  # one control period, ns


def test_silent_from_the_crash_state_until_the_stamped_end():
    gate = RecoveryGate()
    gate.on_crash_state()
    gate.on_active(True)
    assert not gate.answered(1 * T) and gate.recovering  # the core drops it: recovering
    gate.on_active(False)  # the Bool alone does not hand the ticks back
    assert gate.recovering
    gate.on_end(2 * T)
    assert not gate.recovering


def test_state_of_the_last_recovery_tick_is_answered_by_recovery_in_either_order():
    # recovery/end first, then the state of the tick recovery commanded last: dropped.
    gate = RecoveryGate()
    gate.on_active(True)
    gate.on_end(5 * T)
    assert gate.answered(5 * T)
    assert not gate.answered(6 * T)
    assert gate.states_answered_by_recovery == 1
    # The rule ends with the first later state: an older stamp afterwards is not silenced.
    assert not gate.answered(5 * T)


def test_active_before_the_crash_state_does_not_start_a_grace_count():
    gate = RecoveryGate(grace=2)
    gate.on_active(True)
    gate.on_crash_state()
    for k in range(10):
        gate.answered(k * T)
    assert gate.recovering and gate.fallbacks == 0


def test_missing_recovery_messages_resume_after_the_grace_states():
    gate = RecoveryGate(grace=3)
    gate.on_crash_state()  # no recovery node: no recovery/active=true ever comes
    for k in range(3):
        gate.answered(k * T)
        assert gate.recovering
    gate.answered(3 * T)
    assert not gate.recovering and gate.fallbacks == 1
    # recovery/active=false without recovery/end (a restarted recovery node) resumes the same way.
    gate.on_active(True)
    gate.on_active(False)
    for k in range(4):
        gate.answered((10 + k) * T)
    assert not gate.recovering and gate.fallbacks == 2


def test_a_late_crash_state_of_an_ended_recovery_does_not_silence_the_agent():
    # A busy agent may read recovery/end before the crash states sensed during that recovery.
    gate = RecoveryGate()
    gate.on_crash_state()
    gate.on_active(True)
    gate.on_active(False)
    gate.on_end(10 * T)
    assert gate.answered(6 * T)  # a crash state of the pause, read late: dropped before on_crash_state
    assert not gate.recovering
    assert not gate.answered(11 * T)
