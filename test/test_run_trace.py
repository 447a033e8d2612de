"""A simulated run collected step by step and drawn: the hook the experiment's greedy evaluation calls."""
from PIL import Image

from qpicar_ros.core.layout import ACTION_FORWARD
from sim_bridge.run_trace import RunTrace
from sim_bridge.world import World, WorldConfig


def test_a_run_into_the_wall_is_traced_with_its_crashes_and_drawn(tmp_path):
    world = World(WorldConfig(circle_obstacles=((0.3, 0.3, 0.05),)), seed=2)
    trace = RunTrace(world.config)
    forward = world.car.action_twist(ACTION_FORWARD)
    trace.add(world.reset())
    contacts = 0
    for _ in range(120):
        result = world.step(*forward)
        trace.add(result, crashed=result.contact)  # here contact stands in for the crash rule
        if result.contact:
            contacts += 1
            trace.add(world.reset())
    assert contacts >= 2 and len(trace.crashes) == contacts
    assert len(trace.poses) == 1 + 120 + contacts
    assert trace.arena.radius == world.config.arena_radius and trace.arena.circles == ((0.3, 0.3, 0.05),)
    figure = trace.write_figure(tmp_path / "trajectory.png", title="straight ahead")
    gif = trace.write_animation(tmp_path / "run.gif", max_frames=8)
    with Image.open(figure) as image:
        assert image.format == "PNG"
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames == 8
