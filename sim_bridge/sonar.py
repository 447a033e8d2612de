"""The six ultrasonic sensors of the simulated car: cone ray casting and the Octasonic measurement model (no ROS).

Each sonar is a cone sampled with a few rays; the reading is the nearest echo
along any ray, as a real sonar reports its first echo. Rays are cast
analytically against the circular arena wall and the extra obstacles (circles
and segments), vectorised over all rays with numpy: fast enough for thousands
of steps per second. The measurement adds seeded Gaussian noise, rounds to
1 cm like the Octasonic board and maps out-of-range values by REP 117
(+inf beyond max range, -inf below min range, NaN for a dropped reading).
"""
import math

import numpy as np

from qpicar_ros.core.layout import SONARS


def mount_points(car_length: float, car_width: float) -> dict[str, tuple[float, float]]:
    """Where each sonar sits on the car's outline (car frame, m): front/rear on the ends, diagonals on the
    front corners, sides at mid-length."""
    hl, hw = car_length / 2.0, car_width / 2.0
    return {
        "left_diag": (hl, hw),
        "front": (hl, 0.0),
        "right_diag": (hl, -hw),
        "left": (0.0, hw),
        "right": (0.0, -hw),
        "rear": (-hl, 0.0),
    }


class SonarArray:
    """Ray geometry of the six cones in the car frame, cast into the world in one vectorised call."""

    def __init__(self, car_length: float, car_width: float, half_angle: float, rays_per_sonar: int):
        mounts = mount_points(car_length, car_width)
        offsets = np.linspace(-half_angle, half_angle, rays_per_sonar) if rays_per_sonar > 1 else np.zeros(1)
        self.names = tuple(s.name for s in SONARS)
        self.rays_per_sonar = len(offsets)
        angles = np.concatenate([s.angle + offsets for s in SONARS])
        self._ux, self._uy = np.cos(angles), np.sin(angles)  # ray directions, car frame
        origins = np.repeat(np.array([mounts[s.name] for s in SONARS]), self.rays_per_sonar, axis=0)
        self._mx, self._my = origins[:, 0].copy(), origins[:, 1].copy()  # ray origins, car frame
        # For echo_distances: ray directions as angles, and each sonar's mount in polar form (car frame).
        self._ray_angles = angles
        mount = np.array([mounts[s.name] for s in SONARS])
        self._mount_r, self._mount_a = np.hypot(mount[:, 0], mount[:, 1]), np.arctan2(mount[:, 1], mount[:, 0])
        self._sonar_geometry = [  # plain floats per sonar for wall_echo: (mount radius, mount angle, ray angles)
            (float(self._mount_r[i]), float(self._mount_a[i]),
             tuple(float(a) for a in angles[i * self.rays_per_sonar:(i + 1) * self.rays_per_sonar]))
            for i in range(len(self.names))
        ]

    def distances(self, x: float, y: float, yaw: float, wall_radius: float, circles, segments) -> np.ndarray:
        """True distance (m) to the nearest echo of each sonar, in SONARS order."""
        c, s = math.cos(yaw), math.sin(yaw)
        ox, oy = x + c * self._mx - s * self._my, y + s * self._mx + c * self._my
        dx, dy = c * self._ux - s * self._uy, s * self._ux + c * self._uy
        t = _ray_inside_circle(ox, oy, dx, dy, wall_radius)
        for cx, cy, r in circles:
            t = np.minimum(t, _ray_outside_circle(ox - cx, oy - cy, dx, dy, r))
        for x1, y1, x2, y2 in segments:
            t = np.minimum(t, _ray_segment(ox, oy, dx, dy, x1, y1, x2, y2))
        return t.reshape(len(self.names), self.rays_per_sonar).min(axis=1)

    def echo_distances(self, x, y, yaw, wall_radius: float, circles, segments, min_cos_incidence: float) -> np.ndarray:
        """Like distances(), but each sonar from its own pose (arrays x, y, yaw in SONARS order), and a surface
        hit at an incidence whose cosine is below `min_cos_incidence` sends no echo: the ray sees past it."""
        n = self.rays_per_sonar
        ox = np.repeat(x + self._mount_r * np.cos(yaw + self._mount_a), n)
        oy = np.repeat(y + self._mount_r * np.sin(yaw + self._mount_a), n)
        heading = np.repeat(yaw, n) + self._ray_angles
        dx, dy = np.cos(heading), np.sin(heading)
        # The arena wall from inside: t = sqrt(b^2 - c) - b, and the hit point's normal gives cos = sqrt(b^2 - c) / R.
        b = ox * dx + oy * dy
        c = ox * ox + oy * oy - wall_radius * wall_radius
        root = np.sqrt(np.maximum(b * b - c, 0.0))
        t = np.where(c >= 0.0, 0.0, np.where(root < min_cos_incidence * wall_radius, np.inf, root - b))
        if circles or segments:
            t = np.minimum(t, self._obstacle_echoes(ox, oy, dx, dy, circles, segments, min_cos_incidence))
        return t.reshape(len(self.names), n).min(axis=1)

    def wall_echo(self, i: int, x: float, y: float, yaw: float, wall_radius: float, min_cos_incidence: float) -> float:
        """echo_distances() of sonar i alone in an arena without obstacles, in plain Python: cheaper than numpy for
        the few sonars the board pings in one step."""
        mount_r, mount_a, ray_angles = self._sonar_geometry[i]
        ox, oy = x + mount_r * math.cos(yaw + mount_a), y + mount_r * math.sin(yaw + mount_a)
        c = ox * ox + oy * oy - wall_radius * wall_radius
        if c >= 0.0:
            return 0.0  # the sonar is in or beyond the wall
        nearest, min_root = math.inf, min_cos_incidence * wall_radius
        for a in ray_angles:
            b = ox * math.cos(yaw + a) + oy * math.sin(yaw + a)
            root = math.sqrt(b * b - c)  # b^2 - c > 0 inside the circle
            if root >= min_root and root - b < nearest:
                nearest = root - b
        return nearest

    @staticmethod
    def _obstacle_echoes(ox, oy, dx, dy, circles, segments, min_cos_incidence: float) -> np.ndarray:
        def echo(t, cos_incidence):
            return np.where((t > 0.0) & (cos_incidence < min_cos_incidence), np.inf, t)

        t = np.full(ox.shape, np.inf)
        for cx, cy, r in circles:  # the normal at the hit point: cos = |b + t| / r
            tc = _ray_outside_circle(ox - cx, oy - cy, dx, dy, r)
            with np.errstate(invalid="ignore"):
                t = np.minimum(t, echo(tc, np.abs((ox - cx) * dx + (oy - cy) * dy + tc) / r))
        for x1, y1, x2, y2 in segments:  # cos = |d x e| / |e|
            ex, ey = x2 - x1, y2 - y1
            ts = _ray_segment(ox, oy, dx, dy, x1, y1, x2, y2)
            t = np.minimum(t, echo(ts, np.abs(dx * ey - dy * ex) / math.hypot(ex, ey)))
        return t


def _ray_inside_circle(ox, oy, dx, dy, radius: float) -> np.ndarray:
    """Distance along each unit ray from inside a circle (centre 0) to its rim; 0 for an origin on or outside it."""
    b = ox * dx + oy * dy
    c = ox * ox + oy * oy - radius * radius
    t = np.sqrt(np.maximum(b * b - c, 0.0)) - b
    return np.where(c >= 0.0, 0.0, t)


def _ray_outside_circle(ox, oy, dx, dy, radius: float) -> np.ndarray:
    """Distance along each unit ray (origins relative to the circle's centre) to a solid circle; inf on a miss,
    0 for an origin inside it."""
    b = ox * dx + oy * dy
    c = ox * ox + oy * oy - radius * radius
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    hit = (disc >= 0.0) & (t >= 0.0)
    return np.where(c <= 0.0, 0.0, np.where(hit, t, np.inf))


def _ray_segment(ox, oy, dx, dy, x1: float, y1: float, x2: float, y2: float) -> np.ndarray:
    """Distance along each unit ray to the segment (x1, y1)-(x2, y2); inf on a miss or a parallel ray."""
    ex, ey = x2 - x1, y2 - y1
    px, py = x1 - ox, y1 - oy
    denom = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (px * ey - py * ex) / denom
        u = (px * dy - py * dx) / denom
    hit = (np.abs(denom) > 1e-12) & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    return np.where(hit, t, np.inf)


def measure(
    true_distances: np.ndarray,
    rng: np.random.Generator,
    noise_std: float,
    dropout_probability: float,
    min_range: float,
    max_range: float,
    resolution: float = 0.01,
) -> list[float]:
    """The board's readings (m) of true distances: noise, 1 cm rounding, REP 117 out-of-range values.

    Draws the same amount of randomness every call, so a seed reproduces a run
    whatever the readings are. Plain Python per value: faster than numpy for six.
    """
    n = len(true_distances)
    noise = (rng.standard_normal(n) * noise_std).tolist()
    dropped = (rng.random(n) < dropout_probability).tolist()
    readings = []
    for d, e, drop in zip(np.asarray(true_distances).tolist(), noise, dropped, strict=True):
        r = round((d + e) / resolution) * resolution if math.isfinite(d) else d
        if drop:
            r = math.nan
        elif r < min_range:
            r = -math.inf
        elif r > max_range:
            r = math.inf
        readings.append(r)
    return readings
