"""The README's lines of docs/bench/graph_train.json (scripts/bench_graph_train.py): training through the full ROS
graph, this tree beside a reference tree in one run, and the graph's start-up; and of docs/bench/online_speed.json
(scripts/bench_online_speed.py): the online DQN through the graph beside DQN (ReLU). For
sim_bridge.reports.readme_results."""
import statistics

ARM_WORDS = {"reference": "reference (commit {commit})", "single": "this tree, `executor:=single`",
             "events": "this tree (default `executor: events`)"}


def graph_train_lines(numbers: dict) -> list[str]:
    arms, rounds = numbers["arms"], numbers["rounds"]
    ref, new = arms[0], arms[-1]
    words = {a: ARM_WORDS.get(a, a).format(commit=numbers["reference_commit"]) for a in arms}
    lines = [f"Training through the full ROS graph (issue 23): the DQN (ReLU) row of `qpicar experiment` (path `ros`, "
             f"every node its own process), {numbers['minutes']:g} simulated min per run, {len(rounds)} round(s), each "
             f"training once per arm in a fresh process, the order turning each round. The reference is the tree "
             f"of commit {numbers['reference_commit']} (before issue 23); `executor:=single` puts this tree's four "
             f"nodes on the SingleThreadedExecutor they spun on before. Wall time from the graph's start to its end, "
             f"start-up included (the experiment's own figure).", "",
             "| round | " + " | ".join(f"{words[a]}: wall s (x real time)" for a in arms) + " | "
             + " | ".join(f"{a} speed-up over {ref}" for a in arms[1:]) + " | crashes " + " / ".join(arms) + " |",
             "|---|" + "---|" * (2 * len(arms) - 1) + "---|"]
    for k, r in enumerate(rounds, 1):
        lines.append(f"| {k} | " + " | ".join(f"{r[a]['wall_s']:.1f} ({r[a]['speedup']:.1f}x)" for a in arms) + " | "
                     + " | ".join(f"{r[ref]['wall_s'] / r[a]['wall_s']:.2f}x" for a in arms[1:]) + " | "
                     + " / ".join(str(r[a]["crashes"]) for a in arms) + " |")
    up = numbers["speedup_over_reference"]
    median_new = statistics.median(r[new]["speedup"] for r in rounds)
    issue, ratio = numbers["issue_reference"], numbers["target_ratio"]
    target_s = numbers["minutes"] * 60 / numbers["target_speedup"]
    lines += ["", "Speed-up over the reference in this run (geometric mean of the rounds): "
              + ", ".join(f"{words[a]} {up[a]:.2f}x" for a in arms[1:]) + ". Target, as a ratio (issue 23 measured "
              f"the reference at {issue['wall_s']:g} s on this machine, to be {target_s:.0f} s): >= "
              f"{ratio['train']:.2f}x: {_met(numbers['target_met_in_run'])}. Absolute, >= "
              f"{numbers['target_speedup']:g}x real time ({numbers['minutes']:g} simulated min in <= {target_s:.0f} s) "
              f"at this run's load: {_met(numbers['absolute_target_met_in_run'])} ({new}: median {median_new:.1f}x)."]
    if "starts" in numbers:
        first = {a: [s[a]["first_command_s"] for s in numbers["starts"]] for a in arms}
        quicker = numbers["start_speedup_over_reference"]
        lines += ["", f"Start-up of the sim graph (dqn) under the launcher, launch -> first cmd_vel, "
                      f"{len(numbers['starts'])} start(s) per arm, interleaved: " + ", ".join(
                          f"{a} median {statistics.median(first[a]):.2f} s ({min(first[a]):.2f} to "
                          f"{max(first[a]):.2f})" for a in arms)
                  + f"; {new} {quicker[new]:.2f}x as quick as the reference (geometric mean of the starts). Target, "
                  f"as a ratio (issue 23: {issue['first_command_s']:g} s, to be "
                  f"{numbers['target_first_command_s']:g} s): >= {ratio['start']:.2f}x: "
                  f"{_met(numbers['first_command_target_met_in_run'])}. Absolute, <= "
                  f"{numbers['target_first_command_s']:g} s ({new}) at this run's load: "
                  f"{_met(numbers['absolute_first_command_target_met_in_run'])}."]
    return lines


def _met(met: bool) -> str:
    return "met in this run" if met else "not met in this run"


def online_speed_lines(numbers: dict) -> list[str]:
    rounds, ratios = numbers["rounds"], numbers["ratio_per_seed"]
    lines = [f"Issue 20's speed line: the online budget's DQN ({numbers['online_file']}: input car, task reward, "
             f"n-step 4, 64-64, replay, a mini-batch every 4 transitions) and DQN (ReLU), the report's row, each "
             f"training {numbers['minutes']:g} "
             f"simulated min through the sim graph (path `ros`, every node its own process) per seed, in fresh "
             f"processes, the order turning with the seed.", "",
             "| seed | DQN (ReLU): wall s | online DQN: wall s | online / ReLU |", "|---|---|---|---|"]
    for seed, (r, ratio) in enumerate(zip(rounds, ratios, strict=True)):
        lines.append(f"| {seed} | {r['dqn_relu']['wall_s']:.1f} | {r['online']['wall_s']:.1f} | {ratio:.2f} |")
    ci = numbers.get("ratio_geomean_ci95")  # older records have none
    spread = f" [{ci[0]:.2f}, {ci[1]:.2f}] (95 % bootstrap interval over the seeds)" if ci else ""
    lines += ["", f"Geometric mean of the ratios {numbers['ratio_geomean']:.2f}{spread}: the online DQN trains "
              f"{'no slower' if numbers['no_slower_in_run'] else 'slower'} than DQN (ReLU) through the graph in "
              "this run (the line asks for at most 1)."]
    return lines
