"""The simulated QPiCar in its circular arena: pymunk contact, bicycle kinematics, six cone sonars (no ROS).

    world = World(WorldConfig(), seed=0)
    result = world.reset()                  # random collision-free pose
    result = world.step(0.25, 0.0)          # one control period of a Twist (linear.x m/s, angular.z rad/s)
    result.readings["front"], result.contact, result.pose, result.time

The car is a kinematic pymunk body (a rectangle) moved by the bicycle model of
qpicar_ros.core.car_model.CarModel, integrated exactly over substeps short enough
that no substep moves it further than the contact skin. A substep that would
push the car's body into the wall or an obstacle is refused and the car stops
there, touching: `contact` is the pymunk overlap of the car (plus the skin)
with any wall shape, the ground truth for tests and statistics.
"""
import math

import numpy as np
import pymunk

from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.layout import SONAR_BY_NAME
from sim_bridge.fidelity_models import Board, Drivetrain, PoseHistory, measure_ping
from sim_bridge.sonar import SonarArray, measure
from sim_bridge.world_config import OBSTACLE_WIDTHS, StepResult, WorldConfig, grouped_obstacles

# The configuration and the step record live in world_config.py, re-exported: `from sim_bridge.world import ...`.
__all__ = ["OBSTACLE_WIDTHS", "StepResult", "World", "WorldConfig", "grouped_obstacles"]


class World:
    def __init__(self, config: WorldConfig | None = None, seed: int | None = 0):
        self.config = cfg = config or WorldConfig()
        self.car: CarModel = cfg.car
        self.rng = np.random.default_rng(seed)
        self.time = 0.0  # s, simulated: steps * control_period (a product, so it does not drift like a sum)
        self._steps = 0
        self.space = pymunk.Space()
        self._add_walls()
        # The car's shapes stay out of the space: they are only queried against it.
        self._body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._touch_shape = pymunk.Poly.create_box(self._body, (cfg.car_length, cfg.car_width), radius=cfg.contact_skin)
        self._reset_shape = pymunk.Poly.create_box(
            self._body, (cfg.car_length, cfg.car_width), radius=max(cfg.reset_clearance, 1e-6)
        )
        self.sonars = SonarArray(cfg.car_length, cfg.car_width, cfg.sonar_half_angle, cfg.sonar_rays)
        # Inside this radius (of the car's centre) the car cannot touch the circular wall: skip the query.
        self._free_radius = cfg.arena_radius - cfg.car_radius - cfg.contact_skin
        self._has_obstacles = bool(cfg.circle_obstacles or cfg.segment_obstacles)
        self._pose = (0.0, 0.0, 0.0)
        self._depth = 0.0  # overlap of the car plus skin with the walls at _pose
        self._move_to(0.0, 0.0, 0.0)
        self._fidelity_episode()

    # -- fidelity hooks (sim_bridge/fidelity.py); the ideal profile keeps the original paths -------------------
    def _fidelity_episode(self) -> None:
        """Sample this episode's fidelity parameters and restart the drivetrain, board and pose history."""
        cfg = self.config
        self.fidelity = profile = cfg.fidelity.sampled(self.rng)  # plain numbers; no draw for constants
        self._drivetrain = self._board = None
        if not cfg.fidelity.actuation.is_ideal:
            self._drivetrain = Drivetrain(profile.actuation, self.car.max_steering, self.car.forward_speed,
                                          self.car.wheelbase)
        if not cfg.fidelity.sensing.is_ideal:
            channels = tuple(SONAR_BY_NAME[name].channel for name in self.sonars.names)
            board = Board(profile.sensing, channels, 0.0)
            board.phase = float(self.rng.uniform(0.0, board.cycle)) if board.cycle > 0.0 else 0.0
            self._board = board
            self._history = PoseHistory(self._history_span())
            self._history.restart(self.time, self._pose)
            self._min_cos = math.cos(profile.sensing.grazing_angle)
        self._reversing = False  # the last moving command was a reverse (a recovery): see step()

    def _history_span(self) -> float:
        """s of poses the board's readings can need: a whole cycle, one slot, one control period and the delay."""
        s = self._board.s
        return self._board.cycle + s.ping_period + self.config.control_period + s.delay

    def _next_episode(self) -> None:
        """The car drives forward again after a recovery's reverse: a new episode of the same run draws every range
        of the profile anew (one call, as at a reset). The servo, the motor, the board's slots and held readings
        and the pose history carry on: the car is where it is, only its parameters change."""
        self.fidelity = profile = self.config.fidelity.sampled(self.rng)
        if self._drivetrain is not None:
            self._drivetrain.retune(profile.actuation)
        if self._board is not None:
            self._board.retime(profile.sensing, self.time)
            self._history.span = max(self._history.span, self._history_span())
            self._min_cos = math.cos(profile.sensing.grazing_angle)

    def _add_walls(self) -> None:
        cfg = self.config
        n = cfg.wall_segments
        # Vertices just outside the circle so every chord's midpoint lies on it: the wall is never nearer than
        # arena_radius (what the sonars see analytically), and at most 0.2 mm further (n = 128).
        r = cfg.arena_radius / math.cos(math.pi / n)
        pts = [(r * math.cos(2 * math.pi * i / n), r * math.sin(2 * math.pi * i / n)) for i in range(n)]
        static = self.space.static_body
        shapes = [pymunk.Segment(static, pts[i], pts[(i + 1) % n], 0.0) for i in range(n)]
        shapes += [pymunk.Circle(static, r_, (x, y)) for x, y, r_ in cfg.circle_obstacles]
        shapes += [pymunk.Segment(static, (x1, y1), (x2, y2), 0.0) for x1, y1, x2, y2 in cfg.segment_obstacles]
        self.space.add(*shapes)

    # -- state -------------------------------------------------------------------------------------------------
    @property
    def pose(self) -> tuple[float, float, float]:
        return self._pose

    def set_pose(self, x: float, y: float, yaw: float) -> StepResult:
        """Put the car at (x, y, yaw) (even into a wall: tests do) and sense there."""
        self._move_to(x, y, yaw)
        self._teleported()
        return self._result((0.0, 0.0))

    def reset(self, seed: int | None = None) -> StepResult:
        """A random pose whose outline is at least reset_clearance from every wall; the clock keeps running."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        cfg = self.config
        max_r = cfg.arena_radius - cfg.car_radius - cfg.reset_clearance
        for _ in range(1000):
            r = max_r * math.sqrt(self.rng.random())  # uniform over the disc
            phi, yaw = self.rng.uniform(-math.pi, math.pi, size=2)
            self._move_to(r * math.cos(phi), r * math.sin(phi), float(yaw))
            if self._has_obstacles:
                self._place_body()
                if self.space.shape_query(self._reset_shape):
                    continue
            if not cfg.fidelity.is_ideal:
                self._fidelity_episode()
            self._teleported()
            return self._result((0.0, 0.0))
        raise RuntimeError("no collision-free pose found in 1000 tries: obstacles fill the arena")

    # -- dynamics ----------------------------------------------------------------------------------------------
    def _teleported(self) -> None:
        if self._drivetrain is not None:
            self._drivetrain.stop()
        if self._board is not None:
            self._history.restart(self.time, self._pose)

    def step(self, linear_x: float, angular_z: float) -> StepResult:
        """Advance one control period holding the Twist (linear.x, angular.z); return what the sensors see."""
        cfg = self.config
        if not (math.isfinite(linear_x) and math.isfinite(angular_z)):
            linear_x, angular_z = 0.0, 0.0  # a NaN or infinite command stops the car
        speed = max(-cfg.max_speed, min(cfg.max_speed, float(linear_x)))
        if speed < 0.0:
            self._reversing = True
        elif speed > 0.0 and self._reversing:
            self._reversing = False
            self._next_episode()  # the command stream decides, so every path redraws on the same tick
        steering = self.car.steering_from_twist(speed, float(angular_z))
        if self._drivetrain is not None:
            moved = self._drive_train(speed, steering)
        else:
            yaw_rate = self.car.yaw_rate(speed, steering)
            moved = (speed, yaw_rate) if self._drive(speed, yaw_rate, cfg.control_period, cfg.substeps) else (0.0, 0.0)
        self._steps += 1
        self.time = self._steps * cfg.control_period
        if self._board is not None and self._drivetrain is None:
            self._history.add(self.time, self._pose)
        return self._result(moved)

    def _drive_train(self, speed: float, steering: float) -> tuple[float, float]:
        """One control period through the servo, linkage and motor (fidelity.Drivetrain); returns the mean twist."""
        cfg, train = self.config, self._drivetrain
        n = train.a.substeps
        dt = cfg.control_period / n
        target = train.steady_speed(speed)
        noise = float(self.rng.standard_normal()) * train.a.yaw_rate_noise_std if train.a.yaw_rate_noise_std else 0.0
        distance = turned = 0.0
        for i in range(n):
            v, w = train.substep(steering, target, dt, noise)
            if v != 0.0 and not self._drive(v, w, dt, 1) and not self._slide(v, w, dt):
                train.stop()
            else:
                distance += v * dt
                turned += w * dt
            if self._board is not None:
                self._history.add(self._steps * cfg.control_period + (i + 1) * dt, self._pose)
        return distance / cfg.control_period, turned / cfg.control_period

    def _drive(self, speed: float, yaw_rate: float, dt: float, min_substeps: int) -> bool:
        """Move `dt` at (speed, yaw rate): one exact arc far from walls, else contact substeps; False if blocked."""
        if speed == 0.0:
            return True
        if self._path_is_free(speed, yaw_rate, dt):
            self._move_to(*self._arc(speed, yaw_rate, dt))
            return True
        n = max(min_substeps, math.ceil(abs(speed) * dt / self.config.contact_skin))
        return all(self._try_move(speed, yaw_rate, dt / n) for _ in range(n))

    def _slide(self, speed: float, yaw_rate: float, dt: float) -> bool:
        """Fidelity path: a move into a wall is pushed back out along the contact normal, so the car slides along
        the wall (wheels and a real wall do that) instead of sticking flush to it forever; False if that fails."""
        before, skin = self._pose, self.config.contact_skin
        self._move_to(*self._arc(speed, yaw_rate, dt))
        for _ in range(4):
            if self._depth <= skin:
                return True
            # Every wall shape touched (a side flush on the polygon wall touches several): push out along their
            # normals (from _penetration's query, pointing into the walls) weighted by depth, by the deepest depth.
            nx = ny = 0.0
            for hit in self._hits:
                depth = max(abs(p.distance) for p in hit.contact_point_set.points)
                nx += hit.contact_point_set.normal.x * depth
                ny += hit.contact_point_set.normal.y * depth
            norm = math.hypot(nx, ny)
            if norm == 0.0:
                break
            push = (self._depth - 0.5 * skin) / norm
            x, y, yaw = self._pose
            self._move_to(x - nx * push, y - ny * push, yaw)
        self._move_to(*before)
        return False

    def _path_is_free(self, speed: float, yaw_rate: float, dt: float) -> bool:
        """True when the car cannot reach any wall within `dt`: one exact arc then replaces the substeps."""
        if self._has_obstacles or self._depth > 0.0:
            return False
        x, y, _ = self._pose
        # The centre moves at most this far: the rear axle's path plus the swing of the centre about it.
        reach = math.hypot(speed, self.config.rear_axle_x * yaw_rate) * dt
        return math.hypot(x, y) + reach < self._free_radius

    def _arc(self, speed: float, yaw_rate: float, dt: float) -> tuple[float, float, float]:
        """The pose after `dt` of the bicycle model, integrated exactly: the rear axle runs on a circle."""
        x, y, yaw = self._pose
        ax = self.config.rear_axle_x
        rx, ry = x + ax * math.cos(yaw), y + ax * math.sin(yaw)
        new_yaw = yaw + yaw_rate * dt
        if abs(yaw_rate) > 1e-9:
            rho = speed / yaw_rate
            rx += rho * (math.sin(new_yaw) - math.sin(yaw))
            ry -= rho * (math.cos(new_yaw) - math.cos(yaw))
        else:
            rx += speed * dt * math.cos(yaw)
            ry += speed * dt * math.sin(yaw)
        new_yaw = math.atan2(math.sin(new_yaw), math.cos(new_yaw))
        return rx - ax * math.cos(new_yaw), ry - ax * math.sin(new_yaw), new_yaw

    def _try_move(self, speed: float, yaw_rate: float, dt: float) -> bool:
        """Move one substep, or refuse it (and stay) if it would push the body into a wall it was not in."""
        before = self._pose
        was_penetrating = self._depth > self.config.contact_skin
        self._move_to(*self._arc(speed, yaw_rate, dt))
        if self._depth > self.config.contact_skin and not was_penetrating:
            self._move_to(*before)
            return False
        return True

    def _move_to(self, x: float, y: float, yaw: float) -> None:
        self._pose = (float(x), float(y), float(yaw))
        self._depth = self._penetration()

    def _place_body(self) -> None:
        x, y, yaw = self._pose
        self._body.position = (x, y)
        self._body.angle = yaw

    def _penetration(self) -> float:
        """How deep (m) the car plus its skin overlaps any wall shape; 0 when it does not touch."""
        x, y, _ = self._pose
        if not self._has_obstacles and x * x + y * y < self._free_radius * self._free_radius:
            return 0.0
        self._place_body()
        self._hits = hits = self.space.shape_query(self._touch_shape)  # kept for _slide
        if not hits:
            return 0.0
        # Any overlap counts: a grazing touch can report a zero depth.
        return max([1e-9] + [abs(p.distance) for h in hits for p in h.contact_point_set.points])

    # -- sensing -----------------------------------------------------------------------------------------------
    def true_distances(self) -> dict[str, float]:
        """Noise-free distance (m) to the nearest echo of each sonar at the current pose."""
        cfg = self.config
        d = self.sonars.distances(*self._pose, cfg.arena_radius, cfg.circle_obstacles, cfg.segment_obstacles)
        return dict(zip(self.sonars.names, d.tolist(), strict=True))

    def _result(self, moved: tuple[float, float]) -> StepResult:
        cfg = self.config
        if self._board is not None:
            return self._board_result(moved)
        d = self.sonars.distances(*self._pose, cfg.arena_radius, cfg.circle_obstacles, cfg.segment_obstacles)
        r = measure(d, self.rng, cfg.sonar_noise_std, cfg.sonar_dropout, cfg.sonar_min_range, cfg.sonar_max_range)
        readings = dict(zip(self.sonars.names, r, strict=True))
        return StepResult(self.time, readings, self._depth > 0.0, self._pose, moved,
                          dict.fromkeys(self.sonars.names, self.time))

    def _board_result(self, moved: tuple[float, float]) -> StepResult:
        """The Octasonic's held readings now: each sonar's latest finished ping, seen from the pose at its time.
        With a sensing delay the car gets now what the board held `delay` earlier (the capture times stay true)."""
        cfg, board, now = self.config, self._board, self.time
        held_at = now - board.s.delay  # now itself without a delay
        slots = board.slots(held_at)
        times = [board.capture_time(k, held_at) for k in slots]
        # Pinged since the last step; only a newer slot replaces a held reading (a delay drawn longer at a new
        # episode shows the held readings until newer pings reach the car, never an older one again).
        new = [i for i, k in enumerate(slots) if k > board.slot_of[i]]
        if new:
            poses = [self._history.at(times[i]) for i in new]
            if self._has_obstacles:
                p = np.array([self._history.at(t) for t in times])
                all_d = self.sonars.echo_distances(p[:, 0], p[:, 1], p[:, 2], cfg.arena_radius, cfg.circle_obstacles,
                                                   cfg.segment_obstacles, self._min_cos).tolist()
                d = [all_d[i] for i in new]
            else:
                d = [self.sonars.wall_echo(i, *pose, cfg.arena_radius, self._min_cos)
                     for i, pose in zip(new, poses, strict=True)]
            m = len(new)
            normals = self.rng.standard_normal(m).tolist()
            u = self.rng.random(3 * m).tolist()
            # Two independent dropout causes: the World's and the board's.
            dropout = 1.0 - (1.0 - cfg.sonar_dropout) * (1.0 - board.s.dropout)
            for j, i in enumerate(new):
                board.slot_of[i] = slots[i]
                board.captured[i] = times[i]
                board.held[i] = measure_ping(d[j], normals[j], u[j], u[m + j], u[2 * m + j], board.s, dropout,
                                             cfg.sonar_noise_std, cfg.sonar_min_range, cfg.sonar_max_range)
        names = self.sonars.names
        return StepResult(now, dict(zip(names, board.held, strict=True)), self._depth > 0.0, self._pose, moved,
                          dict(zip(names, board.captured, strict=True)))
