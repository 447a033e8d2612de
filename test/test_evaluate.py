"""`qpicar evaluate`, the drives under it, the discounted returns of the diagnosis, and `qpicar train-policy`."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from qpicar_ros.cli.main import main
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from sim_bridge import evaluation
from sim_bridge.policy_training import CHECKPOINT_NAME, TrainingConfig, train


def test_discounted_returns_stop_at_each_crash_and_at_the_end():
    trace = [(1.0, False), (2.0, True), (4.0, False), (8.0, False)]
    # from each decision: 1 + 0.5*2 | 2 (the crash) | 4 + 0.5*8 | 8 (the drive ends)
    assert evaluation.discounted_returns(trace, 0.5) == pytest.approx((2.0 + 2.0 + 8.0 + 8.0) / 4)
    assert evaluation.discounted_returns(trace, 0.0) == pytest.approx(15.0 / 4)
    assert math.isnan(evaluation.discounted_returns([], 0.9))


def test_evaluate_writes_a_run_per_seed_and_a_summary(tmp_path, capsys):
    out = tmp_path / "reactive.json"
    assert main(["evaluate", "reactive", "--seeds", "100-101", "--minutes", "1", "--workers", "2",
                 "--returns", "task:0.9", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "seconds per crash" in printed and "task@0.9" in printed
    result = json.loads(out.read_text())
    assert [r["seed"] for r in result["runs"]] == [100, 101]
    for run in result["runs"]:
        assert {"seed", "crashes", "duration_s", "forward_share"} <= set(run)
        assert run["duration_s"] == pytest.approx(60.0)
        assert run["seconds_per_crash"] == pytest.approx(60.0 / max(run["crashes"], 1))
    s = result["summary"]
    assert s["seeds"] == 2 and s["total_crashes"] == sum(r["crashes"] for r in result["runs"])
    assert s["seconds_per_crash"]["low"] <= s["seconds_per_crash"]["mean"] <= s["seconds_per_crash"]["high"]
    assert "return:task@0.9" in s
    # the same seed drives the same (parallel or not)
    again = evaluation.drive(evaluation.policy_overrides("reactive"), 100, 60.0)
    assert again["crashes"] == result["runs"][0]["crashes"]


def test_one_number_is_one_seed_not_a_count(tmp_path):
    out = tmp_path / "one.json"
    assert main(["evaluate", "reactive", "--seeds", "101", "--minutes", "0.1", "--json", str(out)]) == 0
    assert [r["seed"] for r in json.loads(out.read_text())["runs"]] == [101]


def test_evaluate_refuses_what_it_cannot_drive(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "missing.npz"), "--minutes", "0.1"]) == 2
    assert "no such checkpoint" in capsys.readouterr().out
    assert main(["evaluate", "reactive", "--perturb", "nope", "--minutes", "0.1"]) == 2
    assert main(["evaluate", "reactive", "--returns", "task:2", "--minutes", "0.1"]) == 2


def test_a_cem_checkpoint_drives_its_weights_and_a_perturbation_changes_the_world(tmp_path):
    core = AgentCore(AgentConfig(algorithm="cem", input="car", reward="task", learn=False))
    core.learner.search.mean = np.zeros(core.learner.policy.n_params)  # all ties: always action 0, full left
    path = tmp_path / "left.npz"
    core.save(path)
    agent = evaluation.policy_overrides(str(path))
    assert agent["algorithm"] == "cem" and agent["input"] == "car"
    as_file = evaluation.drive(agent, 100, 60.0)
    left = evaluation.drive(evaluation.policy_overrides("full_left"), 100, 60.0)
    assert as_file["forward_share"] == 0.0 and as_file["crashes"] == left["crashes"]
    from sim_bridge import stress

    delayed = evaluation.drive(agent, 100, 60.0, stress.overrides("motor_lag")["sim"])
    assert delayed != as_file


def test_a_cem_policy_on_top_of_reactive_sees_its_action_and_can_drive_as_it(tmp_path):
    """cem_reactive: the input's last three values are the reactive baseline's action (one-hot) on the state's
    levels; weights that score only that input drive as the reactive baseline does, crash for crash; the setting
    is part of the checkpoint's architecture (evaluate reads it from the file, a mismatch refuses to load)."""
    from qpicar_ros.core.layout import STATE_SENSORS
    from qpicar_ros.learning.agent import load_or_create
    from qpicar_ros.learning.agent_config import N_REACTIVE
    from qpicar_ros.learning.baselines import reactive_action
    from qpicar_ros.learning.checkpoint import CheckpointError

    config = AgentConfig(algorithm="cem", input="car", reward="task", learn=False, cem_reactive=True)
    core = AgentCore(config)
    levels = (2, 1, 0, 2, 2)  # the right diagonal nearer: reactive turns left
    ranges, ages = dict.fromkeys(STATE_SENSORS, 0.5), dict.fromkeys(STATE_SENSORS, 0.0)
    observation = core.observe(levels, ranges, ages)
    assert observation.size == config.cem_inputs() == AgentConfig(algorithm="cem", input="car").cem_inputs() + 3
    assert observation[-N_REACTIVE:].tolist() == np.eye(3)[reactive_action(levels)].tolist() == [1.0, 0.0, 0.0]
    weights = np.zeros((3, config.cem_inputs() + 1))
    weights[np.arange(3), config.cem_inputs() - N_REACTIVE + np.arange(3)] = 1.0  # score a: 1 when reactive picks a
    core.learner.search.mean = weights.ravel()
    path = tmp_path / "on_reactive.npz"
    core.save(path)
    agent = evaluation.policy_overrides(str(path))
    assert agent["cem_reactive"] is True
    mine, reactive = (evaluation.drive(a, 100, 120.0) for a in (agent, evaluation.policy_overrides("reactive")))
    assert mine["crashes"] == reactive["crashes"] > 0 and mine["forward_share"] == reactive["forward_share"]
    with pytest.raises(CheckpointError, match="cem_reactive"):
        load_or_create(path, AgentConfig(algorithm="cem", input="car", learn=False))
    with pytest.raises(ValueError, match="algorithm=cem"):
        AgentConfig(algorithm="dqn", input="car", cem_reactive=True)


def test_train_policy_writes_a_checkpoint_the_evaluation_loads_and_refuses_to_overwrite(tmp_path):
    config = TrainingConfig(population=4, elite=2, drives=1, drive_seconds=20.0, max_generations=2, validate_every=1,
                            validation_seconds=20.0, workers=1)
    result = train(config, tmp_path)
    assert [g["generation"] for g in result["generations"]] == [1, 2]
    assert result["best_generation"] in (1, 2)
    assert result["observation"][0] == "range.left_diag"
    assert (tmp_path / "training.json").exists()
    agent = evaluation.policy_overrides(str(tmp_path / CHECKPOINT_NAME))
    assert evaluation.drive(agent, 100, 10.0)["duration_s"] == pytest.approx(10.0)
    with pytest.raises(FileExistsError):
        train(config, tmp_path)


def test_a_room_drive_weighs_as_one_drive_in_the_fitness_not_by_its_crashes():
    import math

    from sim_bridge.policy_training import CIRCLE, ROOM, _fitness

    def drive(crashes):
        return {"duration_s": 600.0, "crashes": crashes, "forward_share": 0.3}

    circle = [drive(1), drive(1)]
    # without rooms: the circle's drives pooled, as the committed policy was trained
    assert _fitness(circle, [CIRCLE, CIRCLE]) == pytest.approx(math.log(1200 / 3))
    # one room drive of three counts a third, whatever its crashes (pooled, its 59 crashes made it all)
    with_room = _fitness([*circle, drive(59)], [CIRCLE, CIRCLE, ROOM])
    assert with_room == pytest.approx((2 * math.log(1200 / 3) + math.log(600 / 60)) / 3)
    better_circle = _fitness([drive(0), drive(0), drive(59)], [CIRCLE, CIRCLE, ROOM])
    assert better_circle - with_room == pytest.approx(2 / 3 * math.log(3))  # the circle's gain still shows
    # the forward floor: in the circle always; in rooms only with room_forward_floor
    timid = [*circle, {**drive(59), "forward_share": 0.0}]
    assert _fitness(timid, [CIRCLE, CIRCLE, ROOM]) == pytest.approx(with_room - 5.0 * 0.25 / 3)
    assert _fitness(timid, [CIRCLE, CIRCLE, ROOM], room_forward_floor=False) == pytest.approx(with_room)
    # a floor of its own (--min-forward, --forward-penalty): the circle's 0.3 above 0.2, the room's 0 short of it
    assert _fitness(timid, [CIRCLE, CIRCLE, ROOM], floor=(0.2, 30.0)) == pytest.approx(with_room - 30.0 * 0.2 / 3)
    assert _fitness(circle, [CIRCLE, CIRCLE], floor=(0.4, 30.0)) == pytest.approx(math.log(1200 / 3) - 30.0 * 0.1)


def test_training_rooms_are_drawn_from_the_seed_lie_inside_the_arena_and_validation_meets_both():
    from sim_bridge.policy_training import ARENA_RADIUS, ROOM_WALLS, VALIDATION_SEEDS, random_room

    assert random_room(7) == random_room(7) != random_room(8)
    for seed in range(50):
        room = random_room(seed)
        walls, pillars = len(room["segment_obstacles"]) // 4, len(room["circle_obstacles"]) // 3
        assert 1 <= walls + pillars and walls <= ROOM_WALLS  # never the stress room's four walls
        for x, y, r in zip(*[iter(room["circle_obstacles"])] * 3, strict=True):
            assert x * x + y * y < (ARENA_RADIUS - r) ** 2
    config = TrainingConfig(room_share=0.5)
    sims = [config.training_drive(s)[1] for s in range(200)]
    rooms = [bool(sim.get("segment_obstacles") or sim.get("circle_obstacles")) for sim in sims]
    assert 0.35 < sum(rooms) / len(rooms) < 0.65  # room_share 0.5
    assert all(k in config.training_drive(0)[1] for k in config.randomisation)
    sims = [(s, sim) for s, _, sim in config.validation_drives()]
    assert [s for s, _ in sims] == [*VALIDATION_SEEDS, *VALIDATION_SEEDS] and sims[0][1] == {}
    assert [s for s, _, _ in TrainingConfig().validation_drives()] == list(VALIDATION_SEEDS)  # the default: no rooms
    # a drive in a training room runs (a collision-free start is found)
    assert evaluation.drive({"policy": "full_left"}, 301, 30.0, sims[6][1])["duration_s"] == pytest.approx(30.0)


def test_polygon_rooms_have_five_or_six_walls_in_range_and_the_default_rooms_are_as_before():
    import hashlib

    from sim_bridge.policy_training import ARENA_RADIUS, ROOM_WALL_DISTANCE, VALIDATION_SEEDS, polygon_room, random_room

    sides = set()
    for seed in range(100):
        room = polygon_room(seed)
        walls = list(zip(*[iter(room["segment_obstacles"])] * 4, strict=True))
        sides.add(len(walls))
        for x0, y0, x1, y1 in walls:  # each a chord of the arena circle, ROOM_WALL_DISTANCE from the centre
            assert math.hypot(x0, y0) == pytest.approx(ARENA_RADIUS + 0.005)
            assert math.hypot(x1, y1) == pytest.approx(ARENA_RADIUS + 0.005)
            distance = abs(x0 * y1 - x1 * y0) / math.hypot(x1 - x0, y1 - y0)
            assert ROOM_WALL_DISTANCE[0] <= distance <= ROOM_WALL_DISTANCE[1]
        assert len(room["circle_obstacles"]) // 3 <= 2
    assert sides == {5, 6}  # never the stress room's four walls
    # half the rooms polygons with room_polygons, drawn from the seed; validation meets both kinds
    config = TrainingConfig(room_share=0.5, room_polygons=True)
    polygons = [len(config.room(s)["segment_obstacles"]) // 4 >= 5 for s in range(400)]
    assert 0.4 < sum(polygons) / len(polygons) < 0.6
    assert config.room(11) == config.room(11)
    rooms = config.validation_drives()[len(VALIDATION_SEEDS):]
    room_walls = {len(sim["segment_obstacles"]) // 4 for _, _, sim in rooms}
    assert room_walls & {5, 6} and room_walls - {5, 6}
    # without room_polygons, the rooms main drew before polygon rooms existed (sha256 of their JSON)
    def digest(value):
        return hashlib.sha256(json.dumps(value).encode()).hexdigest()[:16]

    assert digest([random_room(s) for s in range(20)]) == "5a374cde47c4832b"
    chords = TrainingConfig(room_share=0.5)
    validation = [(s, sim) for s, _, sim in chords.validation_drives()]
    assert digest([chords.training_drive(s)[1] for s in range(20)] + validation) == "55d89dab2bb59b16"
    # a drive in a polygon room runs (a collision-free start is found)
    sim = next(sim for _, _, sim in config.validation_drives() if len(sim.get("segment_obstacles", [])) >= 20)
    assert evaluation.drive({"policy": "full_left"}, 302, 30.0, sim)["duration_s"] == pytest.approx(30.0)


@pytest.mark.parametrize("row", ["reactive_car", "best_car"])
def test_a_drive_reproduces_the_committed_evaluation_exactly(row):
    """Speed work on the headless loop (issue 23) must not change a result: seed 100's 10 minutes of the README's
    reactive and cem rows, as committed."""
    root = Path(__file__).resolve().parent.parent
    committed = json.loads((root / "docs/results/best/eval" / f"{row}.json").read_text())
    policy = str(root / committed["policy"]) if committed["policy"].endswith(".npz") else committed["policy"]
    run = evaluation.drive(evaluation.policy_overrides(policy), 100, committed["minutes"] * 60.0, committed["sim"])
    expected = committed["runs"][0]
    assert expected["seed"] == 100
    for key in ("crashes", "duration_s", "forward_share", "crash_free_s", "seconds_per_crash", "reward_per_step"):
        assert run[key] == expected[key], key


def test_pillar_drives_put_one_pillar_near_the_centre_pooled_apart_and_held_to_the_forward_floor():
    from sim_bridge.policy_training import (
        CENTRE_PILLAR_SPREAD,
        CIRCLE,
        PILLARS,
        ROOM,
        VALIDATION_SEEDS,
        _fitness,
        pillared,
        polygon_room,
    )

    assert pillared(3) == pillared(3) != pillared(4)
    walled = 0
    for seed in range(60):
        sim = pillared(seed)
        (x, y, r), walls = sim["circle_obstacles"], sim["segment_obstacles"]
        assert math.hypot(x, y) <= CENTRE_PILLAR_SPREAD and 0.03 <= r <= 0.07  # where a crossing car drives
        assert walls in ([], polygon_room(seed)["segment_obstacles"])  # the circle, or a polygon room's walls
        walled += bool(walls)
    assert 15 < walled < 45
    config = TrainingConfig(room_share=0.3, pillar_share=0.5)
    kinds = [config.training_drive(s)[0] for s in range(400)]
    assert 0.22 < kinds.count(ROOM) / 400 < 0.38 and 0.27 < kinds.count(PILLARS) / 400 < 0.43  # 0.3, 0.7 x 0.5
    assert [kind for _, kind, _ in config.validation_drives()] == \
        [CIRCLE] * len(VALIDATION_SEEDS) + [ROOM] * len(VALIDATION_SEEDS) + [PILLARS] * len(VALIDATION_SEEDS)
    # a curriculum: before pillars_from, those drives are in the empty circle
    late = TrainingConfig(room_share=0.3, pillar_share=0.5, pillars_from=20)
    assert [late.training_drive(s, 19)[0] for s in range(400)].count(PILLARS) == 0
    assert [late.training_drive(s, 20) for s in range(50)] == [config.training_drive(s) for s in range(50)]
    # without pillar_share, every drive is as drawn before pillar drives existed
    plain = TrainingConfig(room_share=0.3)
    assert [plain.training_drive(s)[1] for s in range(60)] == [
        config.randomisation if kind == PILLARS else sim for kind, sim in map(config.training_drive, range(60))]

    def drive(crashes, forward_share=0.3):
        return {"duration_s": 600.0, "crashes": crashes, "forward_share": forward_share}

    # pooled apart from the circle (a third of the fitness whatever its crashes), the floor held there too
    mixed = _fitness([drive(1), drive(1), drive(59)], [CIRCLE, CIRCLE, PILLARS], room_forward_floor=False)
    assert mixed == pytest.approx((2 * math.log(1200 / 3) + math.log(600 / 60)) / 3)
    timid = _fitness([drive(1), drive(1), drive(59, 0.0)], [CIRCLE, CIRCLE, PILLARS], room_forward_floor=False)
    assert timid == pytest.approx(mixed - 5.0 * 0.25 / 3)
    # pillar drives run, in the circle and in a room (a collision-free start is found)
    for seed in (next(s for s in range(300, 400) if pillared(s)["segment_obstacles"]),
                 next(s for s in range(300, 400) if not pillared(s)["segment_obstacles"])):
        assert evaluation.drive({"policy": "full_left"}, seed, 30.0, pillared(seed))["duration_s"] == \
            pytest.approx(30.0)
