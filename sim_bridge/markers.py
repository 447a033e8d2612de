"""What RViz and Foxglove draw of the simulation, as plain line markers in the `odom` frame (no ROS).

    scene = scene_markers(world.config)           # the arena wall and the obstacles: fixed
    car = step_markers(world.config, result)      # the car's outline and each sonar's cone drawn to its reading

Everything is a line strip (a closed polygon or an open path) or a line list (separate segments) in the
arena's frame (`odom`: the arena's centre, REP 103), so the markers show in place without any transform,
also on the pip route where tf2_msgs is missing. sim_bridge/visualisation.py turns them into a
visualization_msgs/MarkerArray. A cone is the sonar's beam: from its mount on the car's outline out to the
distance it reads, across +-sonar_half_angle; a reading of +inf (no echo) is drawn to max_range in grey,
-inf (nearer than min_range) to min_range in red, and a NaN (dropped reading) is not drawn at all.
"""
import math
from dataclasses import dataclass

from qpicar_ros.core.layout import SONARS
from sim_bridge.sonar import mount_points
from sim_bridge.world import StepResult, WorldConfig

FRAME = "odom"
LINE_STRIP, LINE_LIST = "line_strip", "line_list"
WALL_COLOUR = (0.2, 0.2, 0.2, 1.0)
OBSTACLE_COLOUR = (0.55, 0.35, 0.1, 1.0)
CAR_COLOUR = (0.1, 0.3, 0.9, 1.0)
CONTACT_COLOUR = (0.9, 0.1, 0.1, 1.0)  # the car's outline while it touches a wall
ECHO_COLOUR = (0.1, 0.7, 0.2, 0.8)
NO_ECHO_COLOUR = (0.6, 0.6, 0.6, 0.5)  # +inf: drawn to max_range
TOO_NEAR_COLOUR = (0.9, 0.1, 0.1, 0.8)  # -inf: drawn to min_range
LINE_WIDTH = 0.01  # m
CONE_ARC_POINTS = 7
CIRCLE_POINTS = 32


@dataclass(frozen=True)
class MarkerSpec:
    ns: str
    id: int
    kind: str  # LINE_STRIP or LINE_LIST
    points: tuple[tuple[float, float], ...]  # x, y in FRAME (m); z = 0
    colour: tuple[float, float, float, float]  # r, g, b, a in 0..1
    width: float = LINE_WIDTH
    delete: bool = False  # remove this (ns, id): a cone without a reading


def circle(cx: float, cy: float, r: float, n: int) -> tuple[tuple[float, float], ...]:
    """A closed polygon of n vertices on the circle (the first vertex repeated at the end)."""
    points = [(cx + r * math.cos(2 * math.pi * i / n), cy + r * math.sin(2 * math.pi * i / n)) for i in range(n)]
    return tuple(points + points[:1])


def scene_markers(config: WorldConfig) -> list[MarkerSpec]:
    markers = [MarkerSpec("arena", 0, LINE_STRIP, circle(0.0, 0.0, config.arena_radius, config.wall_segments),
                          WALL_COLOUR, 2 * LINE_WIDTH)]
    for k, (x, y, r) in enumerate(config.circle_obstacles):
        markers.append(MarkerSpec("obstacles", k, LINE_STRIP, circle(x, y, r, CIRCLE_POINTS), OBSTACLE_COLOUR,
                                  2 * LINE_WIDTH))
    if config.segment_obstacles:
        points = tuple(p for x1, y1, x2, y2 in config.segment_obstacles for p in ((x1, y1), (x2, y2)))
        markers.append(MarkerSpec("obstacles", len(config.circle_obstacles), LINE_LIST, points, OBSTACLE_COLOUR,
                                  2 * LINE_WIDTH))
    return markers


def to_odom(pose: tuple[float, float, float], x: float, y: float) -> tuple[float, float]:
    """A point of the car's frame (base_link) in odom, the car being at `pose`."""
    px, py, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return px + c * x - s * y, py + s * x + c * y


def car_outline(config: WorldConfig, pose) -> tuple[tuple[float, float], ...]:
    hl, hw = config.car_length / 2.0, config.car_width / 2.0
    corners = ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw), (hl, hw))
    # The nose: a line to the front's centre and back, so the heading shows in a plain outline.
    nose = ((hl + 0.04, 0.0), (hl, -hw))
    return tuple(to_odom(pose, x, y) for x, y in corners + nose)


def cone_length(reading: float, config: WorldConfig) -> float | None:
    """How far a cone is drawn for a Range reading (REP 117); None for a NaN (not drawn)."""
    if math.isnan(reading):
        return None
    if math.isinf(reading):
        return config.sonar_max_range if reading > 0 else config.sonar_min_range
    return reading


def cone(config: WorldConfig, pose, mount: tuple[float, float], angle: float, length: float):
    """The beam's outline in odom: the mount, the arc at `length` across +-half angle, back to the mount."""
    half = config.sonar_half_angle
    mx, my = mount
    arc = [angle - half + 2 * half * i / (CONE_ARC_POINTS - 1) for i in range(CONE_ARC_POINTS)]
    local = [(mx, my)] + [(mx + length * math.cos(a), my + length * math.sin(a)) for a in arc] + [(mx, my)]
    return tuple(to_odom(pose, x, y) for x, y in local)


def step_markers(config: WorldConfig, result: StepResult) -> list[MarkerSpec]:
    markers = [MarkerSpec("car", 0, LINE_STRIP, car_outline(config, result.pose),
                          CONTACT_COLOUR if result.contact else CAR_COLOUR, 1.5 * LINE_WIDTH)]
    mounts = mount_points(config.car_length, config.car_width)
    for k, sonar in enumerate(SONARS):
        reading = result.readings[sonar.name]
        length = cone_length(reading, config)
        if length is None:
            markers.append(MarkerSpec("sonar_cones", k, LINE_STRIP, (), ECHO_COLOUR, delete=True))
            continue
        colour = ECHO_COLOUR if math.isfinite(reading) else NO_ECHO_COLOUR if reading > 0 else TOO_NEAR_COLOUR
        markers.append(MarkerSpec("sonar_cones", k, LINE_STRIP,
                                  cone(config, result.pose, mounts[sonar.name], sonar.angle, length), colour))
    return markers
