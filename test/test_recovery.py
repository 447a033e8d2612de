"""The recovery state machine and the crash log, without ROS."""
import math
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.crashlog import HEADER, MAGIC, CrashLogError, CrashLogWriter, read_crash_log
from qpicar_ros.core.message_records import CrashEvent
from qpicar_ros.core.recovery import STOP, RecoveryConfig, RecoveryController

PERIOD = 0.1
CLEAR = {"front": 1.0, "left_diag": 1.0, "right_diag": 1.0, "rear": 1.0}
CRASHED = {**CLEAR, "front": 0.10}


def run(controller, start, ticks, ranges):
    """Tick `controller` every PERIOD from `start`; `ranges` is a dict or a function of the tick number."""
    steps = []
    for i in range(ticks):
        steps.append(controller.tick(start + i * PERIOD, ranges(i) if callable(ranges) else ranges))
    return steps


def recovery_steps(controller, start, ranges=CRASHED, limit=200):
    """Every step from the crash tick at `start` to the end of the recovery."""
    steps = []
    for i in range(limit):
        steps.append(controller.tick(start + i * PERIOD, ranges(i) if callable(ranges) else ranges))
        if steps[-1].ended:
            return steps
    raise AssertionError("recovery did not end")


def reverse_commands(steps):
    return [s.command for s in steps if s.command is not None and s.command[0] < 0.0]


def test_no_command_while_driving_clear():
    controller = RecoveryController(seed=0)
    steps = run(controller, 0.0, 20, CLEAR)
    assert all(s.command is None and s.crash is None and not s.active for s in steps)


def test_crash_sequence_stop_pause_three_reverse_steps_pause_stop():
    config = RecoveryConfig()
    controller = RecoveryController(config, seed=0)
    run(controller, 0.0, 30, CLEAR)  # 3 s of driving
    steps = recovery_steps(controller, 3.0)
    first, last = steps[0], steps[-1]
    assert first.crash == CrashEvent(episode=1, crash_time=3.0, duration=pytest.approx(3.0))
    assert first.active and first.command == STOP
    assert sum(s.crash is not None for s in steps) == 1  # no second crash while recovering
    assert all(s.active for s in steps[:-1]) and last.ended and not last.active and last.command == STOP

    ticks_per_pause = round(config.pause_before / PERIOD)
    ticks_per_step = round(config.step_duration / PERIOD)
    commands = [s.command for s in steps]
    assert commands[:ticks_per_pause] == [STOP] * ticks_per_pause
    reverse = commands[ticks_per_pause:ticks_per_pause + 3 * ticks_per_step]
    car = config.car
    expected = [car.twist_for(-car.reverse_speed, steering) for steering in controller.steerings]
    for k in range(3):
        assert reverse[k * ticks_per_step:(k + 1) * ticks_per_step] == [pytest.approx(expected[k])] * ticks_per_step
    assert commands[ticks_per_pause + 3 * ticks_per_step:] == [STOP] * (round(config.pause_after / PERIOD) + 1)
    assert set(controller.steerings) <= {car.max_steering, 0.0, -car.max_steering}
    assert (controller.steps_reversed, controller.steps_skipped) == (3, 0)


def test_reverse_twists_turn_the_drawn_way():
    car = CarModel()
    for steering in (car.max_steering, 0.0, -car.max_steering):
        linear_x, angular_z = car.twist_for(-car.reverse_speed, steering)
        assert linear_x == -car.reverse_speed
        assert car.steering_from_twist(linear_x, angular_z) == pytest.approx(steering)


def test_rear_blocked_skips_every_reverse_step():
    controller = RecoveryController(seed=0)
    steps = recovery_steps(controller, 0.0, {**CRASHED, "rear": 0.15})
    assert reverse_commands(steps) == []
    assert (controller.steps_reversed, controller.steps_skipped) == (0, 3)
    assert all(s.command == STOP for s in steps)


@pytest.mark.parametrize("rear", [-math.inf, 0.19])
def test_rear_too_close_counts_as_blocked(rear):
    controller = RecoveryController(seed=0)
    assert reverse_commands(recovery_steps(controller, 0.0, {**CRASHED, "rear": rear})) == []


def test_rear_blocked_midway_cuts_the_reverse_short():
    config = RecoveryConfig()
    controller = RecoveryController(config, seed=0)
    ticks_per_pause = round(config.pause_before / PERIOD)
    blocked_from = ticks_per_pause + 7  # in the second step

    def ranges(i):
        return {**CRASHED, "rear": 0.10 if i >= blocked_from else 1.0}

    steps = recovery_steps(controller, 0.0, ranges)
    assert len(reverse_commands(steps)) == 7
    assert (controller.steps_reversed, controller.steps_skipped) == (2, 1)


def test_rear_far_or_out_of_range_is_clear():
    controller = RecoveryController(seed=0)
    steps = recovery_steps(controller, 0.0, {**CRASHED, "rear": math.inf})
    assert controller.steps_reversed == 3 and reverse_commands(steps)


def steerings_over_crashes(seed, crashes=8):
    controller = RecoveryController(seed=seed)
    drawn, t = [], 0.0
    for _ in range(crashes):
        steps = recovery_steps(controller, t)
        drawn.append(controller.steerings)
        t += len(steps) * PERIOD
    return drawn


def test_same_seed_same_steps_and_seeds_differ():
    assert steerings_over_crashes(7) == steerings_over_crashes(7)
    assert steerings_over_crashes(7) != steerings_over_crashes(8)
    all_steerings = {s for triple in steerings_over_crashes(7, crashes=20) for s in triple}
    assert len(all_steerings) == 3  # left, straight and right all occur


def test_episode_numbering_start_times_and_durations():
    controller = RecoveryController(seed=0, first_episode=5)
    run(controller, 10.0, 20, CLEAR)  # first tick at 10.0 starts episode 5
    steps = recovery_steps(controller, 12.0)
    crash = steps[0].crash
    assert (crash.episode, crash.crash_time, crash.duration) == (5, 12.0, pytest.approx(2.0))
    assert steps[0].episode_start == 10.0
    end = 12.0 + (len(steps) - 1) * PERIOD
    assert controller.episode == 6 and controller.episode_start == pytest.approx(end)
    assert steps[-1].episode_start == pytest.approx(end)  # the next episode starts when recovery ends
    t = end + PERIOD
    run(controller, t, 15, CLEAR)
    second = controller.tick(t + 15 * PERIOD, CRASHED).crash
    assert second.episode == 6 and second.duration == pytest.approx(16 * PERIOD)


def test_crash_right_after_recovery_is_a_new_short_episode():
    controller = RecoveryController(seed=0)
    steps = recovery_steps(controller, 0.0, {**CRASHED, "rear": 0.05})  # could not back off
    t = (len(steps)) * PERIOD
    crash = controller.tick(t, CRASHED).crash
    assert crash.episode == 2 and crash.duration == pytest.approx(PERIOD)


def test_diagonal_crash_is_declared():
    controller = RecoveryController(seed=0)
    assert controller.tick(0.0, {**CLEAR, "right_diag": 0.07}).crash is not None


def test_zero_steps_and_zero_pauses():
    config = RecoveryConfig(reverse_steps=0, pause_before=0.0, pause_after=0.0)
    controller = RecoveryController(config, seed=0)
    first = controller.tick(0.0, CRASHED)
    second = controller.tick(0.1, CRASHED)
    assert first.crash is not None and first.active
    assert second.ended and second.command == STOP


@pytest.mark.parametrize(
    "bad", [dict(reverse_steps=-1), dict(step_duration=-0.1), dict(pause_after=math.nan),
            dict(car=CarModel(reverse_speed=0.0))]
)
def test_config_is_validated(bad):
    with pytest.raises(ValueError):
        RecoveryConfig(**bad)


# --- crash log -------------------------------------------------------------

def test_crash_log_rows_and_restart_continue_numbering(tmp_path):
    path = tmp_path / "log" / "crash_log.csv"
    writer = CrashLogWriter(path)
    assert writer.append(0.0, 3.5).episode == 1
    writer.append(5.5, 9.0)
    lines = path.read_text().splitlines()
    assert lines[0].startswith(MAGIC) and lines[1] == HEADER and lines[2:] == ["1,0.000,3.500,3.500",
                                                                              "2,5.500,9.000,3.500"]
    restarted = CrashLogWriter(path)
    assert restarted.last_episode == 2
    assert restarted.append(10.0, 11.25).episode == 3
    assert [r.episode for r in read_crash_log(path)] == [1, 2, 3]
    with pytest.raises(ValueError, match="not after"):
        restarted.append(12.0, 13.0, episode=3)


def test_a_foreign_file_is_refused_and_left_alone(tmp_path):
    path = tmp_path / "notes.csv"
    path.write_text("my precious notes\n")
    with pytest.raises(CrashLogError, match="not a qpicar_ros crash log"):
        CrashLogWriter(path)
    assert path.read_text() == "my precious notes\n"


def test_kill_9_loses_no_earlier_rows(tmp_path):
    path = tmp_path / "crash_log.csv"
    writer_script = textwrap.dedent(f"""
        import sys
        from qpicar_ros.core.crashlog import CrashLogWriter
        writer = CrashLogWriter({str(path)!r})
        t = 0.0
        while True:
            writer.append(t, t + 1.0)
            t += 2.0
            if writer.last_episode == 20:
                print("20", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", writer_script], stdout=subprocess.PIPE, text=True,
                            cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    try:
        assert proc.stdout.readline().strip() == "20"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    rows = read_crash_log(path)  # every row whole: a partial last line would raise here
    assert len(rows) >= 20
    assert [r.episode for r in rows] == list(range(1, len(rows) + 1))
    assert CrashLogWriter(path).append(0.0, 1.0).episode == len(rows) + 1


def test_a_clock_going_back_starts_a_new_episode_without_a_crash():
    controller = RecoveryController(seed=0)
    run(controller, 100.0, 5, CLEAR)
    controller.tick(100.5, CRASHED)  # recovering, episode 1 ended
    step = controller.tick(0.0, CLEAR)  # the simulator restarted
    assert controller.clock_jumps == 1 and not step.active and step.command is None
    assert controller.episode == 2 and controller.episode_start == 0.0
    crash = controller.tick(2.0, CRASHED).crash
    assert crash.episode == 2 and crash.duration == pytest.approx(2.0)
    controller.tick(2.1, CRASHED)
    controller.tick(1.0, CLEAR)  # back again while recovering: episode 3 starts, no number is used twice
    assert controller.episode == 3 and controller.tick(1.5, CRASHED).crash.episode == 3
