"""`qpicar experiment`: the report's Table 1 in simulation, through the ROS graph or headless."""
import shlex
import sys
import time
from pathlib import Path

# --quick: the README's main job, a few simulated minutes per row (about two minutes of wall time in all).
QUICK = {"minutes_q": 5.0, "minutes_dqn": 5.0, "eval_runs": 3, "eval_minutes": 5.0}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "experiment",
        help="train Q-table, DQN (ReLU), DQN (Softplus) and DQN modern in the simulator; print Table 1",
        description="Train the report's rows (and DQN modern) in the simulator, each through the full ROS graph "
        "in a ROS domain of its own (or --headless), evaluate every trained policy greedily, and write "
        "a results folder: crash logs, checkpoints, table.md, results.json, figures. See msg_notes/experiment.md.",
    )
    p.add_argument("--quick", action="store_true",
                   help=f"shortened run: {QUICK['minutes_q']:g} simulated min per row, {QUICK['eval_runs']} greedy "
                   f"runs of {QUICK['eval_minutes']:g} min (explicit options below still win)")
    p.add_argument("--minutes-q", type=float, default=None, help="Q-table training, simulated minutes (120)")
    p.add_argument("--minutes-dqn", type=float, default=None, help="each DQN training, simulated minutes (75)")
    p.add_argument("--rows", nargs="+", metavar="ROW", default=None,
                   help="train only these rows: qtable dqn_relu dqn_softplus dqn_modern")
    p.add_argument("--no-modern", action="store_true", help="leave out the DQN modern row")
    p.add_argument("--headless", action="store_true", help="train without ROS (same core classes, one loop)")
    p.add_argument("--graph", choices=("processes", "single"), default="processes",
                   help="processes: every node its own process, as `qpicar launch sim` (default); single: the same "
                   "nodes in one executor of this process (deterministic message order)")
    p.add_argument("--seed", type=int, default=0, help="base seed; each row and node derives its own (0)")
    p.add_argument("--eval-runs", type=int, default=None, help="greedy evaluation runs per policy (10; 0: none)")
    p.add_argument("--eval-minutes", type=float, default=None, help="simulated minutes per evaluation run (10)")
    p.add_argument("--eval-seed", type=int, default=1000, help="seed of the first evaluation run (1000)")
    p.add_argument("--eval-path", choices=("headless", "ros", "ros-single"), default="headless",
                   help="evaluate headless (default: fast), or through the ROS graph as processes or in one executor")
    p.add_argument("--profiles", default=None, metavar="P1,P2",
                   help="simulator profiles (sim parameter `profile`), comma-separated: train and evaluate every row "
                   "and baseline on each, e.g. car,ideal (default: the sim's default profile only)")
    p.add_argument("--no-baselines", action="store_true",
                   help="leave out the baselines (random, constant full left, reactive) of the greedy evaluation")
    p.add_argument("--out", type=Path, default=None, help="results folder (default results/<date-time>)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--tensorboard", type=Path, default=None, metavar="DIR",
                   help="per-episode training curves (crash-free time, epsilon, loss, reward) for TensorBoard, one run "
                   "folder per row and seed in DIR (needs the tensorboard extra: pip install '.[tensorboard]')")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def _pick(value, quick: bool, key: str, default):
    if value is not None:
        return value
    return QUICK[key] if quick else default


def run(args) -> int:
    from qpicar_ros.learning.scalar_log import tensorboard_installed
    from sim_bridge.commands.progress import ProgressBar, print_evaluation
    from sim_bridge.experiment import report_specs, run_experiment

    lengths = _lengths(args)
    if lengths is None:
        return 2
    minutes_q, minutes_dqn, eval_runs, eval_minutes = lengths
    try:
        specs = report_specs(minutes_q, minutes_dqn, args.seed, modern=not args.no_modern,
                             only=tuple(args.rows) if args.rows else None)
    except ValueError as err:
        print(f"qpicar experiment: {err}", file=sys.stderr)
        return 2
    out = args.out or Path("results") / time.strftime("%Y%m%d-%H%M%S")
    command = "qpicar " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["experiment"] \
        else "qpicar experiment " + _describe(args)
    path = "headless" if args.headless else ("ros" if args.graph == "processes" else "ros-single")
    profiles = tuple(p.strip() for p in args.profiles.split(",") if p.strip()) if args.profiles else ()
    from sim_bridge.fidelity import PROFILES

    unknown = [p for p in profiles if p not in PROFILES] + [p for i, p in enumerate(profiles) if p in profiles[:i]]
    if unknown:
        print(f"qpicar experiment: --profiles: unknown or repeated {', '.join(unknown)}; known: {', '.join(PROFILES)}",
              file=sys.stderr)
        return 2
    tensorboard = args.tensorboard
    if tensorboard is not None and not tensorboard_installed():
        print(f"qpicar experiment: --tensorboard: tensorboard is not installed (pip install '.[tensorboard]'): no "
              f"training curves written to {tensorboard}", file=sys.stderr)
        tensorboard = None
    bar = None if args.no_progress else ProgressBar()
    try:
        result = run_experiment(specs, out, command, path=path,
                                eval_runs=eval_runs, eval_minutes=eval_minutes, eval_seed=args.eval_seed,
                                eval_path=args.eval_path, figures=not args.no_figures,
                                progress=bar.update if bar else None, on_eval=print_evaluation if bar else None,
                                baselines=[] if args.no_baselines else None, profiles=profiles,
                                tensorboard=tensorboard)
    except (FileExistsError, RuntimeError) as err:
        print(f"qpicar experiment: {err}", file=sys.stderr)
        return 1
    print(result.table)
    print(f"results in {result.out_dir}/")
    return 0


def _lengths(args) -> tuple[float, float, int, float] | None:
    """(minutes_q, minutes_dqn, eval_runs, eval_minutes) from the options and --quick; None (said why) if bad."""
    minutes_q = _pick(args.minutes_q, args.quick, "minutes_q", 120.0)
    minutes_dqn = _pick(args.minutes_dqn, args.quick, "minutes_dqn", 75.0)
    eval_runs = _pick(args.eval_runs, args.quick, "eval_runs", 10)
    eval_minutes = _pick(args.eval_minutes, args.quick, "eval_minutes", 10.0)
    for name, value in (("--minutes-q", minutes_q), ("--minutes-dqn", minutes_dqn), ("--eval-minutes", eval_minutes)):
        if not value > 0:
            print(f"qpicar experiment: {name} must be positive, got {value}", file=sys.stderr)
            return None
    if eval_runs < 0:
        print(f"qpicar experiment: --eval-runs must be >= 0, got {eval_runs}", file=sys.stderr)
        return None
    return minutes_q, minutes_dqn, eval_runs, eval_minutes


def _describe(args) -> str:
    """The options as a command line, for results run from Python (cli.main([...]))."""
    parts = []
    for key, value in sorted(vars(args).items()):
        if key in ("func", "command") or value in (None, False):
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            parts.append(flag)
        elif isinstance(value, list):
            parts.append(flag + " " + " ".join(map(str, value)))
        else:
            parts.append(f"{flag} {shlex.quote(str(value))}")
    return " ".join(parts)
