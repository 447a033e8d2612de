"""`qpicar sweep`: configurations x seeds in parallel, statistics over seeds, learning curves (msg_notes/sweep.md)."""
import shlex
import signal
import sys
import time
from pathlib import Path

from sim_bridge.sweep.grid import ROW_MINUTES, SweepError

DEFAULT_SEEDS = 10


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="train configurations x seeds in parallel (local processes or Ray); mean, 95 %% CI, IQM, curves",
        description="Train every configuration (an experiment row with node parameters on top) on every seed, "
        "headless by default, in parallel on local worker processes or Ray; evaluate the greedy policy every K "
        "simulated minutes; write results.json, table.md and figures. Without options: the report's rows and "
        f"DQN modern, the report's training lengths, {DEFAULT_SEEDS} seeds. An interrupted sweep resumes with "
        "--resume DIR (finished runs are kept and skipped). See msg_notes/sweep.md.",
    )
    what = p.add_argument_group("what to run (or --file)")
    what.add_argument("--file", type=Path, help="a sweep YAML (configurations, grid, seeds, ...; msg_notes/sweep.md)")
    what.add_argument("--rows", nargs="+", metavar="ROW", help="qtable dqn_relu dqn_softplus dqn_modern (all four)")
    what.add_argument("--seeds", default=None, help=f"a count, a range 0-9 or a list 0,3,7 ({DEFAULT_SEEDS})")
    what.add_argument("--minutes-q", type=float, help=f"Q-table training, simulated min ({ROW_MINUTES['qtable']:g})")
    what.add_argument("--minutes-dqn", type=float, help=f"each DQN training, simulated min "
                      f"({ROW_MINUTES['dqn_relu']:g})")
    what.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                      help="a node parameter for every configuration, e.g. sim.sonar_noise_std=0.02 (repeatable)")
    what.add_argument("--vary", action="append", default=[], metavar="NODE.PARAM=V1,V2",
                      help="a grid axis: one configuration per value, e.g. agent.dqn_gamma=0.3,0.9 (repeatable)")
    what.add_argument("--ros", action="store_true",
                      help="train through the ROS graph (every node its own process) instead of headless")
    what.add_argument("--curve-every", type=float, default=None, metavar="K",
                      help="greedy evaluation every K simulated training minutes (5; 0: only after training)")
    what.add_argument("--eval-minutes", type=float, default=None, help="one greedy drive, simulated min (10)")
    what.add_argument("--eval-runs", type=int, default=None, help="greedy drives per curve point (1)")
    how = p.add_argument_group("where to run")
    how.add_argument("--backend", choices=("local", "ray"), default="local",
                     help="local worker processes (default) or Ray tasks (pip install '.[ray]')")
    how.add_argument("--workers", type=int, default=None,
                     help="runs at a time (local: 2; ray: the cluster's CPUs)")
    how.add_argument("--address", default=None, help="ray: an existing cluster (e.g. auto or ray://host:10001)")
    out = p.add_argument_group("results")
    out.add_argument("--out", type=Path, default=None, help="sweep folder (default results/sweep-<date-time>)")
    out.add_argument("--resume", type=Path, default=None, metavar="DIR",
                     help="continue the sweep stored in DIR: its finished runs are kept and skipped")
    out.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    out.add_argument("--no-progress", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def build_spec(args):
    """The SweepSpec the options describe."""
    from sim_bridge.sweep import grid

    options = {}
    if args.file is not None:
        spec = grid.spec_from_yaml(args.file.read_text(), str(args.file))
        if args.rows or args.set or args.vary or args.minutes_q or args.minutes_dqn:
            raise SweepError("--file describes the configurations: leave out --rows, --set, --vary, --minutes-*")
        configurations, seeds = spec.configurations, spec.seeds
        options = {k: getattr(spec, k) for k in ("path", "curve_every_min", "eval_minutes", "eval_runs", "eval_seed")}
    else:
        minutes = {row: (args.minutes_q if row == "qtable" else args.minutes_dqn) or default
                   for row, default in ROW_MINUTES.items()}
        overrides: dict = {}
        for text in args.set:
            node, param, value = grid.parse_assignment(text)
            overrides.setdefault(node, {})[param] = value
        vary = {}
        for text in args.vary:
            key, _, raw = text.partition("=")
            vary[key] = [grid.parse_assignment(f"{key}={v}")[2] for v in raw.split(",")] if raw else []
        configurations = grid.grid_configurations(args.rows or list(ROW_MINUTES), minutes, overrides, vary, "options")
        seeds = grid.parse_seeds(DEFAULT_SEEDS)
    if args.seeds is not None:
        seeds = grid.parse_seeds(args.seeds)
    if args.ros:
        options["path"] = "ros"
    for key, value in (("curve_every_min", args.curve_every), ("eval_minutes", args.eval_minutes),
                       ("eval_runs", args.eval_runs)):
        if value is not None:
            options[key] = value
    return grid.SweepSpec(tuple(configurations), tuple(seeds), **options)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args) -> int:
    from sim_bridge.sweep import summary
    from sim_bridge.sweep.backends import make_backend
    from sim_bridge.sweep.scheduler import open_store, run_sweep

    try:
        if args.resume is not None:
            if args.out is not None and args.out != args.resume:
                raise SweepError("--resume DIR is the sweep folder: leave out --out")
            store = open_store(args.resume)
        else:
            out = args.out or Path("results") / time.strftime("sweep-%Y%m%d-%H%M%S")
            store = open_store(out, build_spec(args))
        backend = make_backend(args.backend, args.workers, args.address)
    except (SweepError, ValueError, OSError) as err:
        print(f"qpicar sweep: {err}", file=sys.stderr)
        return 2
    command = "qpicar " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["sweep"] \
        else "qpicar sweep (from Python)"
    previous = signal.signal(signal.SIGTERM, _interrupt)  # `kill` stops a sweep as Ctrl-C does
    try:
        outcome = run_sweep(store, backend, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"\nqpicar sweep: interrupted; {len(store.records())} finished runs are kept in {store.out_dir}. "
              f"Resume: qpicar sweep --resume {store.out_dir}", file=sys.stderr)
        return 130
    except RuntimeError as err:
        print(f"qpicar sweep: {err}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
    res = summary.results(store.spec, outcome.records, command, backend.name, backend.slots, outcome.wall_s)
    summary.write(store.out_dir, res, with_figures=not args.no_figures)
    print(summary.markdown(res))
    print(f"results in {store.out_dir}/ ({len(outcome.executed)} runs now, {len(outcome.skipped)} finished before)")
    if outcome.failed:
        failed = ", ".join(f"{c} seed {s}" for c, s in outcome.failed)
        print(f"qpicar sweep: {len(outcome.failed)} runs failed ({failed}); after fixing the cause: "
              f"qpicar sweep --resume {store.out_dir}", file=sys.stderr)
        return 1
    return 0
