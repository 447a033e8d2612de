"""`qpicar train-policy`: sim-to-car training of the cem policy, with domain randomisation (msg_notes/agent.md)."""
from pathlib import Path


def register(subparsers) -> None:
    from sim_bridge.policy_training import TrainingConfig

    d = TrainingConfig()
    p = subparsers.add_parser(
        "train-policy",
        help="train the car's cem policy in the simulator (cross-entropy method, domain randomisation)",
        description="Search the weights of the cem policy (a linear policy over the car observation, or with --hidden "
        "one hidden tanh layer beside it) by the "
        "cross-entropy method over whole greedy drives of the headless sim graph, with the car profile's "
        "uncertain parameters randomised; validate every few generations and keep the best. Writes "
        "OUT/policy.npz (a checkpoint the agent node runs with algorithm:=cem input:=car learn:=false) and "
        "OUT/training.json. See msg_notes/agent.md, 'Policy search'.",
    )
    p.add_argument("--out", type=Path, required=True, help="folder for policy.npz and training.json")
    p.add_argument("--budget-minutes", type=float, default=d.budget_minutes,
                   help="minutes of --workers cores (%(default)s), counted as the drives' CPU time")
    p.add_argument("--generations", type=int, default=d.max_generations, help="at most this many generations")
    p.add_argument("--population", type=int, default=d.population, help="candidates per generation (%(default)s)")
    p.add_argument("--elite", type=int, default=d.elite, help="candidates the next generation fits (%(default)s)")
    p.add_argument("--drives", type=int, default=d.drives, help="drives per candidate (%(default)s)")
    p.add_argument("--drive-seconds", type=float, default=d.drive_seconds,
                   help="simulated s of the longest drive (%(default)s; the first generations drive "
                   f"{d.first_drive_seconds:g} s, doubled every {d.lengthen_every} generations)")
    p.add_argument("--validate-every", type=int, default=d.validate_every, help="generations between validations")
    p.add_argument("--room-share", type=float, default=d.room_share,
                   help="share of the drives in a random room (%(default)s; 0: the empty circle only)")
    p.add_argument("--no-room-forward-floor", dest="room_forward_floor", action="store_false",
                   help="in rooms, only the time between crashes counts (not the forward floor)")
    p.add_argument("--room-polygons", action="store_true",
                   help="half the rooms a rounded pentagon or hexagon (flat walls all round; never a square)")
    p.add_argument("--pillar-share", type=float, default=d.pillar_share,
                   help="share of the drives outside rooms with one pillar near the centre, in the circle or a "
                   "polygon room (%(default)s)")
    p.add_argument("--pillars-from", type=int, default=d.pillars_from,
                   help="the generation the pillar drives begin (%(default)s; the empty circle before)")
    _add_fitness_options(p, d)
    p.add_argument("--hidden", type=int, default=d.hidden,
                   help="hidden tanh units of the policy (%(default)s: the linear policy); run the result with "
                   "cem_hidden:=H")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the search and of the training sim seeds")
    p.add_argument("--workers", type=int, default=d.workers, help="drive processes (%(default)s)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT/policy.npz")
    p.set_defaults(func=run)


def _add_fitness_options(p, d) -> None:
    """The fitness's forward floor, and when it begins."""
    p.add_argument("--min-forward", type=float, default=d.min_forward,
                   help="the forward share the fitness asks for (%(default)s; policy_search.fitness)")
    p.add_argument("--forward-penalty", type=float, default=d.forward_penalty,
                   help="log seconds per crash the fitness takes off per unit of forward share below "
                   "--min-forward (%(default)s)")
    p.add_argument("--floor-from", type=int, default=d.floor_from,
                   help="the generation --min-forward and --forward-penalty apply from in training (%(default)s; "
                   "before it the defaults; validation always uses them)")
    p.add_argument("--on-reactive", dest="reactive", action="store_true",
                   help="the policy's input adds the reactive baseline's action (one-hot): learned on top of the "
                   "hand-written controller; run the result with cem_reactive:=true")


def run(args) -> int:
    from sim_bridge.policy_training import TrainingConfig, train

    config = TrainingConfig(budget_minutes=args.budget_minutes, max_generations=args.generations,
                            population=args.population, elite=args.elite, drives=args.drives,
                            drive_seconds=args.drive_seconds,
                            first_drive_seconds=min(TrainingConfig.first_drive_seconds, args.drive_seconds),
                            validate_every=args.validate_every, seed=args.seed,
                            workers=args.workers, room_share=args.room_share,
                            room_forward_floor=args.room_forward_floor, room_polygons=args.room_polygons,
                            pillar_share=args.pillar_share, pillars_from=args.pillars_from,
                            min_forward=args.min_forward, forward_penalty=args.forward_penalty,
                            floor_from=args.floor_from, reactive=args.reactive,
                            hidden=args.hidden)

    def progress(record: dict) -> None:
        valid = record.get("validation")
        line = (f"generation {record['generation']}: fitness best {record['fitness_best']:.3f} median "
                f"{record['fitness_median']:.3f}, {record['wall_s']:.0f} s wall, {record['cpu_s']:.0f} s CPU")
        if valid is not None:
            line += f"; validation {valid:.3f} ({record['validation_seconds_per_crash']:.1f} s per crash"
            if "validation_room_seconds_per_crash" in record:
                line += f", {record['validation_room_seconds_per_crash']:.1f} in rooms"
            if "validation_pillar_seconds_per_crash" in record:
                line += f", {record['validation_pillar_seconds_per_crash']:.1f} with pillars"
            line += ")"
        print(line, flush=True)

    try:
        result = train(config, args.out, args.overwrite, progress)
    except FileExistsError as err:
        print(f"qpicar train-policy: {err}")
        return 2
    print(f"best validated generation {result['best_generation']} ({result['best_validation']:.3f}); "
          f"wrote {args.out / 'policy.npz'} and {args.out / 'training.json'}")
    return 0
