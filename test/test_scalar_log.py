"""ScalarLogger: TensorBoard event files where tensorboard is installed, silence where it is not."""
import builtins

import pytest

from qpicar_ros.learning.scalar_log import ScalarLogger


def test_without_tensorboard_it_warns_once_and_does_nothing(tmp_path, monkeypatch):
    real_import = builtins.__import__

    def no_tensorboard(name, *args, **kwargs):
        if name.startswith(("torch.utils.tensorboard", "tensorboard")):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_tensorboard)
    said = []
    log = ScalarLogger(tmp_path / "runs", warn=said.append)
    assert log.missing and not log.enabled and len(said) == 1 and "pip install '.[tensorboard]'" in said[0]
    log.scalars(1, epsilon=0.5)
    log.close()
    assert not (tmp_path / "runs").exists()


def test_no_directory_means_off():
    log = ScalarLogger(None)
    assert not log.enabled and not log.missing
    log.scalars(1, loss=1.0)


def test_scalars_reach_the_event_file(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    with ScalarLogger(tmp_path / "runs") as log:
        for episode in range(1, 4):
            log.scalars(episode, epsilon=0.7 - 0.005 * episode, loss=None if episode == 1 else 0.1 * episode)
    events = EventAccumulator(str(tmp_path / "runs"))
    events.Reload()
    assert [(e.step, round(e.value, 4)) for e in events.Scalars("epsilon")] == [(1, 0.695), (2, 0.69), (3, 0.685)]
    assert [e.step for e in events.Scalars("loss")] == [2, 3]
