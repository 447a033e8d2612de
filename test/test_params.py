"""One parameter schema: the dataclasses, the config YAML files that mirror them, and the car model group.

Every node declares its parameters from dataclasses (PARAMETERS of its class, qpicar_ros/core/params.py). The
config/*.yaml files repeat every default (documentation a user can copy from); this test keeps them equal.
"""
import math
from dataclasses import dataclass

import pytest
from rclpy.parameter import Parameter
from sim_from_files import sim_node_from

from qpicar_ros.core import graphs, params
from qpicar_ros.core.car_model import CarModel
from qpicar_ros.nodes.agent_node import AgentNode
from qpicar_ros.nodes.discretiser_node import DiscretiserNode
from qpicar_ros.nodes.hardware_node import HardwareNode
from qpicar_ros.nodes.recovery_node import RecoveryNode
from qpicar_ros.recording.recorder_node import RecorderNode
from sim_bridge.sim_node import SimNode

NODE_CLASSES = {"sim": SimNode, "discretiser": DiscretiserNode, "recovery": RecoveryNode, "agent": AgentNode,
                "hardware": HardwareNode, "recorder": RecorderNode}
CAR_PARAMETERS = tuple(s.name for s in params.specs(CarModel))
# Parameters a YAML file cannot show with their default: an empty list (YAML `[]` has no element type).
UNSHOWN = {"circle_obstacles", "segment_obstacles", "topics", "hold_for_readers"}


def node_specs(executable: str) -> dict[str, params.Spec]:
    return {s.name: s for cls in NODE_CLASSES[executable].PARAMETERS for s in params.specs(cls)}


def consumes_car(executable: str) -> bool:
    return set(CAR_PARAMETERS) <= set(node_specs(executable))


@dataclass(frozen=True)
class Inner:
    distance: float = params.field(0.5, "a distance, m", low=0.0, high=1.0, name="inner_distance")
    widths: tuple[int, ...] = params.field((15,), "layer widths")


@dataclass(frozen=True)
class Outer:
    inner: Inner = params.group(Inner)
    mode: str = params.field("a", "a mode", choices=("a", "b"), read_only=False)


def test_the_schema_flattens_groups_builds_checks_and_round_trips():
    specs = {s.name: s for s in params.specs(Outer)}
    assert list(specs) == ["inner_distance", "widths", "mode"]
    assert specs["inner_distance"].path == ("inner", "distance") and specs["widths"].default == [15]
    assert specs["widths"].array is int and not specs["mode"].read_only and specs["inner_distance"].read_only
    built = params.build(Outer, {"inner_distance": 1, "widths": [3, 4], "mode": "b", "other_node": 7})
    assert built == Outer(Inner(1.0, (3, 4)), "b") and isinstance(built.inner.distance, float)
    assert params.build(Outer, params.values(built)) == built
    for bad, why in (({"inner_distance": 2.0}, "outside"), ({"mode": "c"}, "not one of"),
                     ({"inner_distance": "near"}, "expected float"), ({"inner_distance": math.nan}, "not a number"),
                     ({"widths": [1.5]}, r"widths\[0\] = 1.5: expected int"), ({"widths": 3}, "expected a list")):
        with pytest.raises(ValueError, match=why):
            params.build(Outer, bad)


@pytest.mark.parametrize("executable", sorted(NODE_CLASSES))
def test_every_config_key_is_a_parameter_with_its_default(executable):
    values = graphs.config_parameters(graphs.NodeSpec(executable, executable, f"{executable}.yaml"))
    specs = node_specs(executable)
    assert not set(values) - set(specs), "keys no dataclass declares"
    for name, value in values.items():
        s = specs[name]
        assert s.check(value) is None, s.check(value)
        assert type(value) is type(s.default) or isinstance(s.default, float) and isinstance(value, float), name
        assert value == pytest.approx(s.default) if isinstance(value, float) else value == s.default, name
    assert set(specs) - set(values) <= UNSHOWN, "parameters the config file leaves out"


@pytest.mark.parametrize("graph_name", sorted(graphs.GRAPHS))
def test_a_graph_wide_car_model_override_reaches_every_consumer(graph_name, ros_context, tmp_path, monkeypatch):
    monkeypatch.setenv("QPICAR_DATA_DIR", str(tmp_path))
    specs = graphs.graph(graph_name)
    consumers = [s for s in specs if consumes_car(s.executable)]
    assert {s.executable for s in consumers} >= {"agent", "recovery"} and len(consumers) == 3
    per_node, _ = graphs.parse_assignments(["wheelbase:=0.2", "max_steering:=0.6"], specs)
    assert set(per_node) == {s.name for s in consumers}
    car = CarModel(wheelbase=0.2, max_steering=0.6)
    descriptors = []
    for spec in consumers:
        values = graphs.node_parameters(spec, per_node[spec.name])
        if spec.executable == "hardware":
            values["use_fake_devices"] = True
        overrides = [Parameter(k, value=v) for k, v in values.items()]
        node = NODE_CLASSES[spec.executable](context=ros_context, parameter_overrides=overrides)
        try:
            assert node.car == car, spec.name  # the model the node turns steering into yaw rate (or back) with
            assert [p.value for p in node.get_parameters(CAR_PARAMETERS)] == [0.2, 0.6, 0.25, 0.25]
            descriptors.append(node.describe_parameters(list(CAR_PARAMETERS)))
        finally:
            node.destroy_node()
    for d in descriptors[1:]:
        assert d == descriptors[0]
    assert all(d.read_only and d.floating_point_range for d in descriptors[0])
    assert descriptors[0][1].floating_point_range[0].to_value < math.pi / 2  # tan(max_steering) stays finite


def test_a_profile_file_is_taken_by_the_sim_node_as_it_is(tmp_path):
    """msg_notes/sim.md "Profile files": a sim node-parameter YAML after config/sim.yaml, key by key."""
    from sim_bridge.fidelity import ActuationFidelity, FidelityProfile, SensingFidelity

    profile = tmp_path / "my_car.yaml"
    profile.write_text("sim:\n  ros__parameters:\n    profile: ideal\n    sensing_ping_period: [0.05, 0.062]\n"
                       "    sensing_dropout: 0.031\n    sensing_integer_cm: true\n    actuation_substeps: 2\n"
                       "    actuation_battery: []\n")
    with sim_node_from(profile) as node:
        assert node.world.config.fidelity == FidelityProfile(
            SensingFidelity(ping_period=(0.05, 0.062), dropout=0.031, integer_cm=True),
            ActuationFidelity(substeps=2))
        assert 0.05 <= node.world.fidelity.sensing.ping_period <= 0.062  # drawn for the run


def test_launch_arguments_set_the_profile_and_fidelity_parameters_of_the_sim_only():
    from sim_bridge.sim_params import SimParams

    specs = graphs.graph("sim")
    per_node, _ = graphs.parse_assignments(["profile:=ideal", "sensing_ping_period:=[0.05,0.07]"], specs)
    assert per_node == {"sim": {"profile": "ideal", "sensing_ping_period": [0.05, 0.07]}}
    sim = params.build(SimParams, graphs.node_parameters(specs[0], per_node["sim"]))
    assert sim.world.profile == "ideal" and sim.world.fidelity.sensing.ping_period == (0.05, 0.07)
    assert sim.world.fidelity.actuation.is_ideal
