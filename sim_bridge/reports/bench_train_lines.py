"""The README's lines of docs/bench/graph_train.json (scripts/bench_graph_train.py): training through the full ROS
graph, this tree beside a reference tree in one run, and the graph's start-up (sim_bridge.reports.readme_results)."""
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
    lines += ["", "Speed-up over the reference in this run (geometric mean of the rounds): "
              + ", ".join(f"{words[a]} {up[a]:.2f}x" for a in arms[1:]) + f". Target >= {numbers['target_speedup']:g}x "
              f"real time ({numbers['minutes']:g} simulated min in <= "
              f"{numbers['minutes'] * 60 / numbers['target_speedup']:.0f} s): "
              f"{'met' if numbers['target_met_in_run'] else 'not met'} in this run ({new}: median {median_new:.1f}x)."]
    if "starts" in numbers:
        first = {a: [s[a]["first_command_s"] for s in numbers["starts"]] for a in arms}
        lines += ["", f"Start-up of the sim graph (dqn) under the launcher, launch -> first cmd_vel, "
                      f"{len(numbers['starts'])} start(s) per arm, interleaved: " + ", ".join(
                          f"{a} median {statistics.median(first[a]):.2f} s ({min(first[a]):.2f} to "
                          f"{max(first[a]):.2f})" for a in arms)
                  + f". Target <= {numbers['target_first_command_s']:g} s ({new}): "
                  f"{'met' if numbers['first_command_target_met_in_run'] else 'not met'} in this run."]
    return lines
