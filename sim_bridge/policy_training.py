"""Sim-to-car training of the cem policy: the cross-entropy method over whole simulated drives
(`qpicar train-policy`; msg_notes/agent.md, "Policy search").

    result = train(TrainingConfig(budget_minutes=30), Path("docs/results/best"))

Every generation, each candidate of the search (qpicar_ros.learning.policy_search) drives `drives` greedy drives
of `drive_seconds` through the headless sim graph (sim_bridge.evaluation.drive: the agent core and tick path the
agent node runs), all candidates on the same freshly drawn sim seeds, so they are compared on the same rooms and
draws. Its fitness is policy_search.fitness over those drives: log seconds per crash, less a penalty for a
forward share below MIN_FORWARD. The simulator draws
the `car` profile's uncertain parameters anew at every crash episode; RANDOMISATION widens those ranges and adds
the ones the profile holds fixed, so the policy does not fit one guess of the real car (domain randomisation; the
stress set, sim_bridge/stress.py, lies beyond these ranges). With `room_share` > 0 (default 0, as the committed
policy was trained), that share of the drives, and a second set of validation drives, is in a room drawn from the
drive's seed (`random_room`: the circle cut by up to ROOM_WALLS
straight walls, with up to ROOM_PILLARS pillars), so the policy does not fit the empty circle either. With
`room_polygons`, half of those rooms (drawn from the seed too) are `polygon_room`s instead: a rounded pentagon or
hexagon, flat walls all round. The stress set's room, a rounded square with two pillars, lies beyond both: never
four walls. With `pillar_share` > 0 (default 0), that share of the other drives, and a third set of validation
drives, is a pillar drive (`pillared`: one pillar near the centre, in the circle or a polygon room): roomy, so the
forward floor holds there as in the circle, each kind pooled apart in the fitness; with `pillars_from`, only from
that generation on (the validation meets them throughout). Every `validate_every`
generations the search's mean drives the plain `car` profile on the validation seeds, and the best validated mean
is the result.

Seeds: training drives draw sim seeds from TRAINING_SEEDS, validation uses VALIDATION_SEEDS; neither meets the
evaluation seeds of `qpicar evaluate` (100-109) or the sweeps' greedy curves (1000 on).
"""
import json
import math
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from qpicar_ros.core.atomic_io import atomic_write_bytes
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.policy_search import (
    FORWARD_PENALTY,
    MIN_FORWARD,
    CEMConfig,
    CrossEntropySearch,
    fitness,
    make_policy,
    survival,
)
from sim_bridge import evaluation

AGENT = {"algorithm": "cem", "input": "car", "reward": "task"}
DEFAULT_FLOOR = (MIN_FORWARD, FORWARD_PENALTY)  # policy_search.fitness's own forward floor
CHECKPOINT_NAME = "policy.npz"
TRAINING_SEEDS = (1_000_000, 2**31 - 1)
VALIDATION_SEEDS = tuple(range(300, 305))
# sim parameters drawn per crash episode in training: the car profile's ranges widened, and its fixed values
# given a range (config/sim.yaml's fidelity block; the car profile's values in the comments).
RANDOMISATION = {
    "sensing_ping_period": [0.05, 0.07],  # car [0.055, 0.065]
    "sensing_crosstalk_probability": [0.0, 0.002],  # car 0.0005
    "sensing_dropout": [0.01, 0.04],  # car 0.02
    "actuation_servo_slew_rate": [4.2, 6.3],  # car 5.24 rad/s
    "actuation_max_wheel_angle": [0.35, 0.52],  # car [0.384, 0.489] rad (22-28 deg)
    "actuation_motor_time_constant": [0.1, 0.22],  # car 0.15 s
    "actuation_battery": [0.8, 1.1],  # car [0.85, 1.05]
    "actuation_yaw_rate_scale": [0.8, 1.0],  # car [0.85, 1.0]
    "actuation_yaw_rate_noise_std": [0.1, 0.2],  # car 0.15 rad/s
}

# Training rooms (random_room): up to ROOM_WALLS chords of the arena circle, each ROOM_WALL_DISTANCE from the
# centre at a uniform angle, and up to ROOM_PILLARS pillars of ROOM_PILLAR_RADIUS, centres within ROOM_PILLAR_SPREAD
# of the arena's centre. Polygon rooms (polygon_room): POLYGON_SIDES chords as the sides of a rounded regular
# polygon, each side's angle jittered by POLYGON_JITTER, and the pillars as random_room's. The stress room (four
# walls 0.65 m out, two pillars) is neither: its square is a shape the training never draws (hence no 4 sides).
ARENA_RADIUS = 0.725  # m, WorldConfig().arena_radius
ROOM_WALLS = 2
ROOM_WALL_DISTANCE = (0.55, 0.7)
ROOM_PILLARS = 2
ROOM_PILLAR_RADIUS = (0.03, 0.07)
ROOM_PILLAR_SPREAD = 0.45
POLYGON_SIDES = (5, 6)
POLYGON_JITTER = 0.15  # rad, each side's angle off the regular polygon's, uniform in +-this
# Pillar drives (pillared): one pillar within CENTRE_PILLAR_SPREAD of the centre, where a car crossing the arena
# drives. Pillars anywhere within ROOM_PILLAR_SPREAD stand in the lane along the wall too: there every policy,
# reactive and full-lock included, crashed every 5-10 s (validation seeds 300-304), so they taught nothing.
CENTRE_PILLAR_SPREAD = 0.15


def _chord(angle: float, distance: float) -> list[float]:
    """A straight wall [x0, y0, x1, y1]: the chord of the arena circle `distance` from the centre, its normal at
    `angle`."""
    half = math.sqrt((ARENA_RADIUS + 0.005) ** 2 - distance ** 2)  # 5 mm past the circle: no gap at the ends
    nx, ny = math.cos(angle), math.sin(angle)
    return [distance * nx + half * ny, distance * ny - half * nx, distance * nx - half * ny, distance * ny + half * nx]


def _pillars(rng: np.random.Generator, count: int, spread: float = ROOM_PILLAR_SPREAD) -> list[float]:
    """`count` pillars [x, y, r, ...] of ROOM_PILLAR_RADIUS, uniform over the disc of `spread`."""
    circles = []
    for _ in range(count):
        r, rho, phi = rng.uniform(*ROOM_PILLAR_RADIUS), spread * math.sqrt(rng.random()), \
            rng.uniform(0.0, 2 * math.pi)
        circles += [rho * math.cos(phi), rho * math.sin(phi), r]
    return circles


def _room(segments: list[float], circles: list[float]) -> dict[str, list[float]]:
    """sim overrides of a room (flat lists, as the sim parameters take them)."""
    return {"segment_obstacles": [float(v) for v in segments], "circle_obstacles": [float(v) for v in circles]}


def random_room(seed: int) -> dict[str, list[float]]:
    """sim overrides of a training room drawn from `seed`: {"segment_obstacles": [...], "circle_obstacles": [...]};
    at least one wall or pillar."""
    rng = np.random.default_rng([seed, 0x600A])
    walls, pillars = 0, 0
    while walls + pillars == 0:
        walls, pillars = int(rng.integers(ROOM_WALLS + 1)), int(rng.integers(ROOM_PILLARS + 1))
    segments = []
    for _ in range(walls):
        angle, distance = rng.uniform(0.0, 2 * math.pi), rng.uniform(*ROOM_WALL_DISTANCE)
        segments += _chord(angle, distance)
    return _room(segments, _pillars(rng, pillars))


def polygon_room(seed: int) -> dict[str, list[float]]:
    """sim overrides of a rounded-polygon training room drawn from `seed`: n of POLYGON_SIDES flat walls, wall k's
    normal at theta0 + 2 pi k / n + a jitter, each ROOM_WALL_DISTANCE out (the arena's arc rounds the corners a
    wall does not reach), and 0 to ROOM_PILLARS pillars. Flat walls all round, as the stress room has, but never
    its four."""
    rng = np.random.default_rng([seed, 0x9019])
    sides, theta0 = int(rng.choice(POLYGON_SIDES)), rng.uniform(0.0, 2 * math.pi)
    segments = []
    for k in range(sides):
        angle = theta0 + 2 * math.pi * k / sides + rng.uniform(-POLYGON_JITTER, POLYGON_JITTER)
        segments += _chord(angle, rng.uniform(*ROOM_WALL_DISTANCE))
    return _room(segments, _pillars(rng, int(rng.integers(ROOM_PILLARS + 1))))


def pillared(seed: int) -> dict[str, list[float]]:
    """sim overrides of a pillar drive on `seed`: one pillar of ROOM_PILLAR_RADIUS within CENTRE_PILLAR_SPREAD of
    the centre, in the empty circle or (for half the seeds) inside polygon_room(seed)'s walls."""
    rng = np.random.default_rng([seed, 0x9111])
    pillar = _pillars(rng, 1, CENTRE_PILLAR_SPREAD)
    walls = polygon_room(seed)["segment_obstacles"] if rng.random() < 0.5 else []
    return _room(walls, pillar)


CIRCLE, PILLARS, ROOM = "circle", "pillars", "room"  # the kinds of drive, each pooled apart in the fitness


@dataclass(frozen=True)
class TrainingConfig:
    # The budget: minutes of `workers` cores. Counted as the drives' CPU time (at most budget_minutes x 60 x workers
    # s), which on an idle machine is the wall time; on a shared one the wall time is longer, the work the same.
    budget_minutes: float = 30.0
    max_generations: int = 1_000_000
    population: int = 48  # 24 stayed on the full-lock circle for 11 generations
    elite: int = 8
    initial_std: float = 1.0
    noise: float = 0.02
    drives: int = 3  # per candidate and generation, on the generation's seeds
    drive_seconds: float = 600.0  # the longest drive; the first generations drive first_drive_seconds
    first_drive_seconds: float = 150.0  # doubled every `lengthen_every` generations up to drive_seconds
    lengthen_every: int = 5
    validate_every: int = 5
    validation_seconds: float = 600.0
    seed: int = 0
    workers: int = 2
    room_share: float = 0.0  # of the drives in a room (self.room; the committed policy: none); the others in the circle
    room_forward_floor: bool = True  # the fitness's forward floor in rooms too (_fitness)
    room_polygons: bool = False  # half the rooms a polygon_room (the committed runs: random_room only)
    pillar_share: float = 0.0  # of the drives not in a room: a pillar drive (pillared; the committed policy: 0.5)
    pillars_from: int = 0  # the generation pillar drives begin (a curriculum; the committed policy: 20, its best)
    min_forward: float = MIN_FORWARD  # the fitness's forward floor (policy_search.fitness)
    forward_penalty: float = FORWARD_PENALTY  # its cost per unit of forward share below min_forward
    floor_from: int = 0  # the generation that floor applies from in training (before: the defaults); validation: always
    reactive: bool = False  # the policy's input adds the reactive baseline's action (agent cem_reactive)
    hidden: int = 0  # the policy's hidden tanh units (policy_search.make_policy; the committed policy: 0, linear)
    randomisation: dict = field(default_factory=lambda: dict(RANDOMISATION))

    def seconds(self, generation: int) -> float:
        """Drive length in `generation` (from 0): early candidates crash within seconds, so short drives tell
        them apart; better ones crash rarely and need longer drives for the same number of crashes."""
        return min(self.drive_seconds, self.first_drive_seconds * 2 ** (generation // self.lengthen_every))

    def room(self, seed: int) -> dict[str, list[float]]:
        """The room of a room drive on `seed`: a random_room, or with room_polygons for half the seeds a
        polygon_room (drawn from the seed)."""
        polygon = self.room_polygons and np.random.default_rng([seed, 0x5140]).random() < 0.5
        return polygon_room(seed) if polygon else random_room(seed)

    def training_drive(self, seed: int, generation: int = 0) -> tuple[str, dict]:
        """A training drive's kind and sim overrides: the randomisation, and for a share room_share of the seeds
        a room, of the others (from generation pillars_from on) pillar_share a pillar drive (all drawn from the
        seed, so every candidate of a generation meets the same rooms)."""
        draw = np.random.default_rng([seed, 0x5EED])
        if draw.random() < self.room_share:
            return ROOM, dict(self.randomisation) | self.room(seed)
        if draw.random() < self.pillar_share and generation >= self.pillars_from:
            return PILLARS, dict(self.randomisation) | pillared(seed)
        return CIRCLE, dict(self.randomisation)

    def validation_drives(self) -> list[tuple[int, str, dict]]:
        """(seed, kind, sim overrides) of the validation drives: each validation seed in the plain car profile,
        and, when training meets rooms or pillar drives, again in its room and in its pillar drive."""
        rooms = [(s, ROOM, self.room(s)) for s in VALIDATION_SEEDS] if self.room_share > 0 else []
        pillars = [(s, PILLARS, pillared(s)) for s in VALIDATION_SEEDS] if self.pillar_share > 0 else []
        return [(s, CIRCLE, {}) for s in VALIDATION_SEEDS] + rooms + pillars

    @property
    def floor(self) -> tuple[float, float]:
        """The fitness's forward floor: (min_forward, forward_penalty)."""
        return self.min_forward, self.forward_penalty

    def training_floor(self, generation: int) -> tuple[float, float]:
        """The floor of a training generation's fitness: `floor` from floor_from on, the defaults before (a
        curriculum: the first generations learn to drive with the default floor)."""
        return self.floor if generation >= self.floor_from else DEFAULT_FLOOR

    def cem(self) -> CEMConfig:
        return CEMConfig(population=self.population, elite=self.elite, initial_std=self.initial_std,
                         noise=self.noise, hidden=self.hidden)

    def agent(self) -> dict:
        """The agent parameters every drive and the checkpoint are built with: AGENT and the policy's shape."""
        return {**AGENT, "cem_hidden": self.hidden, "cem_reactive": self.reactive}


def _pooled_fitness(runs: list[dict], floor: tuple[float, float] | None = DEFAULT_FLOOR) -> float:
    """policy_search.fitness over drives together with the forward floor (min_forward, forward_penalty); without
    a floor only the time between crashes counts."""
    seconds, crashes = sum(r["duration_s"] for r in runs), sum(r["crashes"] for r in runs)
    if floor is None:
        return survival(seconds, crashes)
    return fitness(seconds, crashes, sum(r["forward_share"] * r["duration_s"] for r in runs) / seconds, *floor)


def _fitness(runs: list[dict], kinds: list[str], room_forward_floor: bool = True,
             floor: tuple[float, float] = DEFAULT_FLOOR) -> float:
    """A candidate's fitness: over its drives of each kind (TrainingConfig.training_drive: circle, pillars, room)
    pooled, the mean of the kinds' weighted by their drives. Pooling all of them, a room's ten-fold crashes
    drowned the circle's: one room drive of three made the fitness that room's. In rooms the forward floor applies
    only with room_forward_floor: the forward share asked of the car is the circle's (issue 20's bar), and in a
    room a policy held to it drives forward into walls; a pillar drive is roomy, floor and all."""
    total = 0.0
    for kind in (CIRCLE, PILLARS, ROOM):
        group = [r for r, k in zip(runs, kinds, strict=True) if k == kind]
        if group:
            total += len(group) * _pooled_fitness(group, floor if kind != ROOM or room_forward_floor else None)
    return total / len(runs)


def train(config: TrainingConfig, out: Path, overwrite: bool = False,
          progress: Callable[[dict], None] | None = None) -> dict:
    """Search, validate, write out/policy.npz and out/training.json; the training record."""
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = out / CHECKPOINT_NAME
    if checkpoint.exists() and not overwrite:
        raise FileExistsError(f"{checkpoint} exists: pass overwrite (--overwrite) to replace it")
    rng = np.random.default_rng(config.seed)
    agent = config.agent()
    inputs = AgentConfig(**agent).cem_input_names()
    search = CrossEntropySearch(config.cem(), make_policy(len(inputs), config.hidden).n_params, rng)
    history, best = [], {"validation": -np.inf, "generation": None, "weights": search.mean.copy()}
    started, cpu = time.monotonic(), 0.0
    with ProcessPoolExecutor(config.workers, mp_context=get_context("spawn")) as pool:
        def run(jobs):
            return list(pool.map(evaluation._drive, jobs))

        while search.generation < config.max_generations and cpu < config.budget_minutes * 60 * config.workers:
            candidates = search.ask()
            seeds = [int(s) for s in rng.integers(*TRAINING_SEEDS, size=config.drives)]
            seconds = config.seconds(search.generation)
            kinds, sims = zip(*(config.training_drive(s, search.generation) for s in seeds), strict=True)
            runs = run([(agent, s, seconds, sim, c) for c in candidates for s, sim in zip(seeds, sims, strict=True)])
            cpu += sum(r["cpu_s"] for r in runs)
            floor = config.training_floor(search.generation)
            fitness = [_fitness(runs[i * config.drives:(i + 1) * config.drives], kinds, config.room_forward_floor,
                                floor) for i in range(len(candidates))]
            search.tell(candidates, fitness)
            record = {"generation": search.generation, "wall_s": time.monotonic() - started,
                      "fitness_best": max(fitness), "fitness_median": float(np.median(fitness)),
                      "sim_s": len(runs) * seconds, "cpu_s": cpu}
            if search.generation % config.validate_every == 0:
                drives = config.validation_drives()
                valid = run([(agent, s, config.validation_seconds, sim, search.mean) for s, _, sim in drives])
                cpu += sum(r["cpu_s"] for r in valid)
                record |= _validation_record(valid, [kind for _, kind, _ in drives], config)
                if record["validation"] > best["validation"]:
                    best = {"validation": record["validation"], "generation": search.generation,
                            "weights": search.mean.copy()}
            history.append(record)
            if progress is not None:
                progress(record)
    result = {"config": asdict(config), "agent": agent, "observation": list(inputs),
              "best_generation": best["generation"], "best_validation": best["validation"],
              "wall_s": time.monotonic() - started, "cpu_s": cpu, "generations": history}
    _save(checkpoint, agent, best["weights"], search, overwrite)
    atomic_write_bytes(out / "training.json", (json.dumps(result, indent=1) + "\n").encode())
    return result


def _validation_record(valid: list[dict], kinds: list[str], config: TrainingConfig) -> dict:
    """A validation's fitness, and its seconds per crash in the plain car profile (the learning curve against
    reactive) apart from its rooms' and its pillars'."""
    record = {"validation": _fitness(valid, kinds, config.room_forward_floor, config.floor)}
    for key, kind in (("validation_seconds_per_crash", CIRCLE), ("validation_room_seconds_per_crash", ROOM),
                      ("validation_pillar_seconds_per_crash", PILLARS)):
        drives = [r for r, k in zip(valid, kinds, strict=True) if k == kind]
        if drives:
            record[key] = float(np.mean([r["seconds_per_crash"] for r in drives]))
    return record


def _save(path: Path, agent: dict, weights: np.ndarray, search: CrossEntropySearch, overwrite: bool) -> None:
    """The best validated weights as a cem checkpoint the agent node loads (learn=false drives its mean)."""
    core = AgentCore(AgentConfig(**agent, learn=False))
    core.learner.search.mean = weights
    core.learner.search.std = search.std
    core.learner.search.generation = search.generation
    core.save(path, overwrite=overwrite)
