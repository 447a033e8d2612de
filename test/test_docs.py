"""The committed evidence: README and docs/results agree, the numbers follow from the committed crash logs, and
every file the README and msg_notes link to is in the repository."""
import json
import math
import re
import subprocess
from pathlib import Path

import pytest

from sim_bridge.experiment.outcome import run_summary
from sim_bridge.reports import readme_results
from sim_bridge.reports.results_report import results_markdown

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
BENCH = ROOT / "docs" / "bench"
# [text](target) and ![alt](target), with an optional "title"
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def committed_record() -> dict:
    return json.loads((RESULTS / "results.json").read_text())


def test_the_readme_shows_the_committed_results():
    readme = (ROOT / "README.md").read_text()
    section = readme_results.results_section(committed_record(), "docs/results")
    assert readme_results.with_results(readme, section) == readme, \
        "run: python -m sim_bridge.reports.readme_results README.md docs/results/results.json"


def test_the_committed_table_is_rendered_from_the_committed_json():
    assert (RESULTS / "table.md").read_text() == results_markdown(committed_record())


def test_the_committed_numbers_follow_from_the_committed_crash_logs():
    for run in committed_record()["runs"]:
        summary = run_summary(RESULTS / run["crash_log"], run["minutes"] * 60.0)
        assert summary.crashes == run["crashes"], run["name"]
        assert summary.mean_duration == run["mean_duration_s"] or \
            (math.isnan(summary.mean_duration) and math.isnan(run["mean_duration_s"])), run["name"]


def test_the_results_section_is_rewritten_between_its_markers_and_nowhere_else(tmp_path):
    readme, record = (ROOT / "README.md").read_text(), committed_record()
    record["runs"][0]["crashes"] += 1000
    (tmp_path / "README.md").write_text(readme)
    (tmp_path / "results.json").write_text(json.dumps(record))
    args = [str(tmp_path / "README.md"), str(tmp_path / "results.json")]
    assert readme_results.main(["--check", *args]) == 1
    assert readme_results.main(args) == 0
    assert readme_results.main(["--check", *args]) == 0
    updated = (tmp_path / "README.md").read_text()
    assert f"| {record['runs'][0]['crashes']} |" in updated
    before, after = readme.split(readme_results.BEGIN), updated.split(readme_results.BEGIN)
    assert before[0] == after[0]
    assert before[1].split(readme_results.END)[1] == after[1].split(readme_results.END)[1]
    # Without the markers nothing is written.
    (tmp_path / "README.md").write_text("# no markers\n")
    assert readme_results.main(args) == 2
    assert (tmp_path / "README.md").read_text() == "# no markers\n"


def committed_benchmarks() -> dict[str, dict]:
    try:
        return readme_results.load_bench(BENCH)
    except FileNotFoundError as missing:  # the merger runs bash scripts/bench.sh and commits docs/bench
        pytest.fail(str(missing))


def test_the_readme_shows_the_committed_benchmarks():
    readme = (ROOT / "README.md").read_text()
    section = readme_results.bench_section(committed_benchmarks(), "docs/bench")
    assert readme_results.with_results(readme, section, readme_results.BENCH_BEGIN, readme_results.BENCH_END) \
        == readme, "run: bash scripts/bench.sh (or python -m sim_bridge.reports.readme_results --section bench " \
                   "README.md docs/bench)"


def test_every_committed_benchmark_names_the_command_date_machine_and_commit_that_produced_it():
    readme = (ROOT / "README.md").read_text()
    for name, record in committed_benchmarks().items():
        assert record["bench"] == name
        assert re.fullmatch(r"\.venv/bin/python scripts/bench_\w+\.py .*--json docs/bench/" + name + r"\.json.*",
                            record["command"]), record["command"]
        assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", record["date"]), record["date"]
        assert record["machine"]["nproc"] >= 1 and record["machine"]["cpu"]
        assert re.fullmatch(r"[0-9a-f]{7,}(-dirty)?", record["commit"]), record["commit"]
        assert ("--quick" in record["command"]) == record["quick"]
        assert f"`{record['command']}`{' (quick)' if record['quick'] else ''}, {record['date']}" in readme


def test_the_benchmark_section_is_rewritten_between_its_markers_and_nowhere_else(tmp_path, capsys):
    readme, records = (ROOT / "README.md").read_text(), committed_benchmarks()
    records["sim"]["numbers"]["headless_steps_per_s"]["ideal"] = 1234567.0
    bench = tmp_path / "docs" / "bench"
    bench.mkdir(parents=True)
    for name, record in records.items():
        (bench / f"{name}.json").write_text(json.dumps(record))
    (tmp_path / "README.md").write_text(readme)
    args = ["--section", "bench", str(tmp_path / "README.md"), str(bench)]
    assert readme_results.main(["--check", *args]) == 1
    assert readme_results.main(args) == 0
    assert readme_results.main(["--check", *args]) == 0
    updated = (tmp_path / "README.md").read_text()
    assert "| 1,234,567 (1.00 x ideal) |" in updated
    assert "[sim.json](docs/bench/sim.json)" in updated
    before, after = readme.split(readme_results.BENCH_BEGIN), updated.split(readme_results.BENCH_BEGIN)
    assert before[0] == after[0]
    assert before[1].split(readme_results.BENCH_END)[1] == after[1].split(readme_results.BENCH_END)[1]
    # A missing file: nothing is written, and the message names the command that writes it.
    (bench / "agent.json").unlink()
    capsys.readouterr()
    assert readme_results.main(args) == 2
    assert "agent.json is missing: run `bash scripts/bench.sh`" in capsys.readouterr().err
    assert (tmp_path / "README.md").read_text() == updated


def relative_links(markdown: str) -> list[str]:
    targets = []
    for target in LINK.findall(markdown):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # https:, mailto:, an anchor in the same page
        targets.append(target.split("#")[0])
    return targets


def test_the_link_finder_sees_links_and_images_and_skips_urls():
    text = "[a](x.md) ![b](fig/p.png) [c](https://e.org/y) [d](#top) [e](../z.md#part \"t\") `code`"
    assert relative_links(text) == ["x.md", "fig/p.png", "../z.md"]


def test_every_relative_link_in_the_readme_and_notes_points_to_a_tracked_file():
    try:
        listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    tracked = set(listed.splitlines())
    folders = {parent.as_posix() for f in tracked for parent in Path(f).parents}
    pages = [ROOT / "README.md", *sorted((ROOT / "msg_notes").glob("*.md")), *RESULTS.glob("*.md")]
    broken = []
    for page in pages:
        for target in relative_links(page.read_text()):
            path = (page.parent / target).resolve()
            rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else None
            if rel not in tracked and rel not in folders:
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert not broken, "links to files git does not track: " + ", ".join(broken)


def test_the_readme_shows_the_committed_sweep():
    from sim_bridge.sweep import summary

    readme = (ROOT / "README.md").read_text()
    res = json.loads((RESULTS / "sweep" / "results.json").read_text())
    section = summary.readme_section(res, "docs/results/sweep")
    assert readme_results.with_results(readme, section, summary.README_BEGIN, summary.README_END) == readme, \
        "run: python -m sim_bridge.sweep.summary docs/results/sweep/results.json README.md"
    table = (RESULTS / "sweep" / "table.md").read_text()
    assert summary.markdown(res) in table, "table.md is rendered from results.json"
