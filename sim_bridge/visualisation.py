"""The sim node's pictures on the ROS graph: `sim/markers` and, where tf2_msgs exists, /tf and /tf_static.

    vis = SimVisualisation(node, world.config)     # in the node's __init__
    vis.publish(result, stamp)                     # every tick; builds messages only for a listener

`sim/markers` (visualization_msgs/MarkerArray, frame `odom`): the markers of sim_bridge/markers.py, the car
and its cones every tick, at most `markers_max_rate` times per wall second (a lockstep sim ticks hundreds of
times a second, faster than anyone looks, and a full array costs about a tick's work to build and serialize).
The arena and obstacles are built once; they go out with the first array after a new subscriber matched and
then every SCENE_REFRESH_S wall seconds (markers stay until replaced). /tf carries odom -> base_link (the
car's pose) every tick; /tf_static (latched) base_link -> sonar_<name>_link for each sonar at its mount on the
car's outline, pointing its way (the same mounts the simulated sonars cast from), so RViz and Foxglove draw
each Range in place. tf2_msgs is part of any ROS install but not of the pip route's wheels: without it the
node says so once and publishes the markers only.
"""
import math
import time

from geometry_msgs.msg import Point, TransformStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker, MarkerArray

from qpicar_ros.core.layout import SONARS
from sim_bridge.markers import FRAME, LINE_LIST, MarkerSpec, scene_markers, step_markers
from sim_bridge.sonar import mount_points

try:
    from tf2_msgs.msg import TFMessage
except ImportError:  # the pip route: no tf2_msgs wheel
    TFMessage = None

MARKERS_TOPIC = "sim/markers"
SCENE_REFRESH_S = 2.0  # wall s between repeats of the fixed scene (for a viewer that cleared its markers)
BASE_FRAME = "base_link"
MARKER_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)  # as tf2_ros's broadcaster
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)  # latched, as tf2_ros's static broadcaster


def to_marker(spec: MarkerSpec) -> Marker:
    marker = Marker()
    marker.header.frame_id = FRAME
    marker.ns, marker.id = spec.ns, spec.id
    if spec.delete:
        marker.action = Marker.DELETE
        return marker
    marker.type = Marker.LINE_LIST if spec.kind == LINE_LIST else Marker.LINE_STRIP
    marker.action = Marker.ADD
    marker.pose.orientation.w = 1.0
    marker.scale.x = spec.width
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = spec.colour
    marker.points = [Point(x=x, y=y) for x, y in spec.points]
    return marker


def set_yaw(quaternion, yaw: float) -> None:
    quaternion.z, quaternion.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)


class SimVisualisation:
    def __init__(self, node, config, max_rate: float):
        self.node, self.config, self.max_rate = node, config, max_rate
        self.marker_pub = node.create_publisher(MarkerArray, MARKERS_TOPIC, MARKER_QOS)
        self._scene = [to_marker(spec) for spec in scene_markers(config)]
        self._last_array = -math.inf  # time.monotonic() of the last array
        self._last_scene = -math.inf
        self._listeners = 0
        self.tf_pub = None
        if TFMessage is None:
            node.get_logger().info("tf2_msgs is not installed (the pip route): no /tf or /tf_static, only "
                                   f"{MARKERS_TOPIC} (frame {FRAME})")
            return
        self.tf_pub = node.create_publisher(TFMessage, "/tf", TF_QOS)
        self.tf_static_pub = node.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        self.tf_static_pub.publish(TFMessage(transforms=self.sonar_transforms(node.get_clock().now().to_msg())))

    def publish(self, result, stamp) -> None:
        listeners = self.marker_pub.get_subscription_count()
        now = time.monotonic()
        if listeners and (self.max_rate <= 0.0 or now - self._last_array >= 1.0 / self.max_rate):
            scene = listeners != self._listeners or now - self._last_scene >= SCENE_REFRESH_S
            self.marker_pub.publish(self.markers(result, stamp, scene))
            self._last_array = now
            if scene:
                self._last_scene, self._listeners = now, listeners
        elif not listeners:
            self._listeners = 0
        if self.tf_pub is not None and self.tf_pub.get_subscription_count():
            self.tf_pub.publish(TFMessage(transforms=[self.base_transform(result, stamp)]))

    def markers(self, result, stamp, scene: bool = True) -> MarkerArray:
        moving = [to_marker(spec) for spec in step_markers(self.config, result)]
        array = MarkerArray(markers=(self._scene if scene else []) + moving)
        for marker in array.markers:
            marker.header.stamp = stamp
        return array

    @staticmethod
    def _transform(stamp, parent: str, child: str, x: float, y: float, yaw: float):
        t = TransformStamped()
        t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
        t.transform.translation.x, t.transform.translation.y = x, y
        set_yaw(t.transform.rotation, yaw)
        return t

    def base_transform(self, result, stamp):
        return self._transform(stamp, FRAME, BASE_FRAME, *result.pose)

    def sonar_transforms(self, stamp) -> list:
        mounts = mount_points(self.config.car_length, self.config.car_width)
        return [self._transform(stamp, BASE_FRAME, s.frame_id, *mounts[s.name], s.angle) for s in SONARS]
