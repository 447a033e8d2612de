"""`ros2 run qpicar_ros hardware`: the real car in place of the simulator (msg_notes/hardware.md).

Six sensor_msgs/Range out (sonar/*), each stamped with the time its channel was read, and after each poll the
poll's sonar/set (the poll's stamp and the six read stamps); geometry_msgs/Twist in (cmd_vel), like the sim node.
Safety: motors stop when cmd_vel stays away longer than cmd_vel_timeout (steady clock),
on the `hardware/emergency_stop` service (latched until released), when a callback
fails, and on shutdown (Ctrl-C, SIGTERM), which also centres the steering.
"""
import math
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Range
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from qpicar_ros.core.layout import CMD_VEL_TOPIC, SONAR_BY_NAME, SONAR_SET_TOPIC, SONARS
from qpicar_ros.hardware.config import HardwareConfig, LibraryMissing, devices_for, make_driver, make_poller
from qpicar_ros.hardware.pca9685 import ChannelError
from qpicar_ros.ros.messages import SonarSetEncoder
from qpicar_ros.ros.node_runner import spin
from qpicar_ros.ros.ros_wiring import ERROR, OK, WARN, Diagnostics, declare_params, diagnostic_status

QOS = QoSProfile(depth=10)  # reliable, volatile (msg_notes/topics.md)
DRIVE_RETRY_PERIOD = 2.0  # s between attempts to bring up a missing PCA9685
BAD_COMMAND_WARN_HOLD = 5.0  # s the drive diagnostic stays WARN after a non-finite cmd_vel


class HardwareNode(Node):
    PARAMETERS = (HardwareConfig,)

    def __init__(self, devices=None, read_clock: Callable[[], int] | None = None, **kwargs):
        super().__init__("hardware", **kwargs)
        # The stamps' clock, integer ns: the node's ROS clock (a test passes a fake one).
        self.read_clock = read_clock or (lambda: self.get_clock().now().nanoseconds)
        self.config = declare_params(self, HardwareConfig)
        self.car = self.config.car()
        self.devices = devices if devices is not None else devices_for(self.config)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.poller = make_poller(self.config, self.devices)
        self.driver, self._resources = None, []
        self._next_drive_attempt = 0.0
        self.estop = False
        self.drive_errors = self.bad_commands = self.commands = 0
        self.last_bad_command = None  # steady time of the last non-finite cmd_vel
        self.drive_error = ""
        self._bring_up_drive()

        self.range_pubs = {s.name: self.create_publisher(Range, s.topic, QOS) for s in SONARS}
        self.set_pub = self.create_publisher(Float64MultiArray, SONAR_SET_TOPIC, QOS)
        self._set_encoder = SonarSetEncoder()
        self.diag = Diagnostics(self, QOS)
        self.create_subscription(Twist, CMD_VEL_TOPIC, self._on_cmd_vel, QOS)
        self.create_service(SetBool, "hardware/emergency_stop", self._on_emergency_stop)
        # Safety timers on the steady clock: they must run even when ROS (sim) time stands still.
        self.create_timer(1.0 / self.config.poll_rate, self._poll, clock=self.steady)
        self.create_timer(min(0.05, self.config.cmd_vel_timeout / 4), self._watchdog, clock=self.steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=self.steady)
        fake = " on FAKE devices" if self.config.use_fake_devices else ""
        self.get_logger().info(f"hardware node up{fake}: SPI {self.config.spi_bus}.{self.config.spi_device}, "
                               f"PCA9685 i2c-{self.config.i2c_bus}@{self.config.pca9685_address:#04x}, "
                               f"cmd_vel timeout {self.config.cmd_vel_timeout} s")

    # --- sonars -------------------------------------------------------------------------------------------
    def _poll(self):
        # Each reading is stamped with the time its channel was read (the channels are read one after the other),
        # the poll's sonar/set with the time after the last read: the tick the state and cmd_vel answer.
        ranges = self.poller.poll(time.monotonic(), self.read_clock)
        stamps = self.poller.read_stamps
        for name, distance in ranges.items():
            sonar = SONAR_BY_NAME[name]
            msg = Range(radiation_type=Range.ULTRASOUND, field_of_view=2.0 * self.config.sonar_half_angle,
                        min_range=self.poller.conversion.min_range, max_range=self.poller.conversion.max_range,
                        range=float(distance))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamps[name], 1_000_000_000)
            msg.header.frame_id = sonar.frame_id
            self.range_pubs[name].publish(msg)
        if ranges:  # a sonar not read is not in the set (None): the set stays incomplete, as a missing reading did
            self.set_pub.publish(self._set_encoder.encode(self.read_clock(), stamps))
        if len(ranges) < len(SONARS):
            self.get_logger().warn(f"sonars: {len(SONARS) - len(ranges)} of {len(SONARS)} not read "
                                   f"({self.poller.last_error})", throttle_duration_sec=2.0)

    # --- drive --------------------------------------------------------------------------------------------
    def _on_cmd_vel(self, msg: Twist):
        if self.driver is None:
            self.get_logger().error(f"cmd_vel ignored: drive not up ({self.drive_error})", throttle_duration_sec=2.0)
            return
        v, w = msg.linear.x, msg.angular.z
        if not (math.isfinite(v) and math.isfinite(w)):
            self.bad_commands += 1
            self.last_bad_command = time.monotonic()
            self.get_logger().warn(f"non-finite cmd_vel ({v}, {w}): stopping", throttle_duration_sec=2.0)
            self._safe_stop()
            return
        self.commands += 1
        if self._guarded(lambda: self.driver.command(v, w, time.monotonic())) is False:
            self.get_logger().warn("cmd_vel ignored: emergency stop latched", throttle_duration_sec=2.0)

    def _watchdog(self):
        if self.driver is None:
            self._bring_up_drive()
            return
        if self._guarded(lambda: self.driver.check_timeout(time.monotonic())):
            self.get_logger().warn(f"no cmd_vel for {self.config.cmd_vel_timeout} s: motors stopped",
                                   throttle_duration_sec=2.0)

    def _on_emergency_stop(self, request, response):
        self.estop = request.data  # kept by the node too, so a drive that comes up later starts latched
        if self.driver is not None:
            self._guarded(lambda: self.driver.emergency_stop(request.data))
        response.success = True
        response.message = "emergency stop latched" if request.data else "emergency stop released"
        self.get_logger().warn(response.message)
        return response

    def _guarded(self, action):
        """Run a drive action; on any exception count it, log it and stop the car."""
        try:
            return action()
        except Exception as exc:
            self.drive_errors += 1
            self.drive_error = repr(exc)
            self.get_logger().error(f"drive failed: {exc!r}: stopping", throttle_duration_sec=1.0)
            self._safe_stop()
            return None

    def _safe_stop(self):
        try:
            self.driver.safe_stop()
        except Exception as exc:  # the bus itself is gone: nothing more can be done from here
            self.drive_error = f"stop failed: {exc!r}"
            self.get_logger().error(self.drive_error, throttle_duration_sec=1.0)

    def _bring_up_drive(self):
        now = time.monotonic()
        if now < self._next_drive_attempt:
            return
        self._next_drive_attempt = now + DRIVE_RETRY_PERIOD
        try:
            self.driver, self._resources = make_driver(self.config, self.devices)
            self.driver.emergency_stop(self.estop)
            self.drive_error = ""
        except (ChannelError, LibraryMissing):  # a channel the chip does not have, or no library: no retry can help
            raise
        except Exception as exc:
            self.drive_errors += 1
            self.drive_error = repr(exc)
            self.get_logger().error(f"PCA9685 / GPIO not available ({exc!r}); retrying every "
                                    f"{DRIVE_RETRY_PERIOD} s", throttle_duration_sec=10.0)

    # --- diagnostics and shutdown -------------------------------------------------------------------------
    def diagnostics(self) -> DiagnosticArray:
        p, d, c = self.poller, self.driver, self.config
        sonar = diagnostic_status(
            "hardware: sonars", OK if p.healthy else ERROR, "ok" if p.healthy else f"failing: {p.last_error}", {
                "polls": p.polls, "spi_errors": p.spi_errors, "impossible_readings": p.impossible_readings,
                "failed_reads": p.failed_reads, "opens": p.opens, "backoff": p.backoff,
                **{f"raw_cm.{k}": v for k, v in p.last_raw.items()}},
            hardware_id=f"octasonic spi{c.spi_bus}.{c.spi_device}")
        if d is None:
            level, message = ERROR, f"not up: {self.drive_error}"
        elif d.estopped:
            level, message = WARN, "emergency stop latched"
        elif self.last_bad_command is not None and time.monotonic() - self.last_bad_command < BAD_COMMAND_WARN_HOLD:
            level, message = WARN, f"non-finite cmd_vel refused, car stopped ({self.bad_commands} so far)"
        else:
            level, message = WARN if self.drive_error else OK, self.drive_error or "ok"
        drive = diagnostic_status(
            "hardware: drive", level, message, {
                "commands": self.commands, "bad_commands": self.bad_commands, "drive_errors": self.drive_errors,
                "timeouts": d.timeouts if d else 0, "estopped": self.estop, "duty": d.motors.duty if d else 0.0,
                "servo_angle_deg": d.steering.angle if d else None},
            hardware_id=f"pca9685 i2c{c.i2c_bus}@{c.pca9685_address:#04x}")
        return self.diag.array([sonar, drive])

    def _publish_diagnostics(self):
        self.diag.pub.publish(self.diagnostics())

    def destroy_node(self):
        """Motors off and wheels straight before anything else goes away."""
        if self.driver is not None:
            self._safe_stop()
            self.get_logger().info("shutting down: motors stopped, steering centred")
        for resource in self._resources:
            try:
                resource.close()
            except Exception as exc:
                self.get_logger().warn(f"closing {resource!r}: {exc!r}")
        self.driver, self._resources = None, []
        self.poller.close()
        return super().destroy_node()


def main(args=None):
    spin(HardwareNode, args)
