"""msg_notes against the parameter declarations: every node parameter is in its node's parameter table with its
default (and its range, where the table has a range column), and no table names a parameter the node lacks. The
fidelity table of msg_notes/sim.md is checked against the fidelity fields: the ideal profile's and the car's values.

A table is one whose header starts with `parameter` or `name` and has a `default` column (or, for the fidelity
fields, `ideal` and `car` columns). A row names one or more parameters in backticks and gives as many defaults
(or one for all), comma-separated, each the first word of its part (units and remarks after it are prose).
"""
import dataclasses
import math
import re
from pathlib import Path

import pytest
import yaml
from test_params import NODE_CLASSES, node_specs

from qpicar_ros.core import graphs
from sim_bridge import fidelity

MSG_NOTES = Path(__file__).resolve().parents[1] / "msg_notes"
# Where each node's parameters are documented.
DOCS = {"sim": ["sim.md"], "discretiser": ["discretiser.md"], "recovery": ["recovery.md"],
        "agent": ["agent.md", "car_learner.md"], "hardware": ["hardware.md"], "recorder": ["cli.md"]}
ROS_OWN = {"use_sim_time"}  # rclpy declares it on every node
FIDELITY_PARTS = {"sensing": fidelity.SensingFidelity, "actuation": fidelity.ActuationFidelity}


def tables(text: str):
    """Each markdown table of `text` as (header cells, rows of cells)."""
    out, lines = [], text.splitlines()
    for i, line in enumerate(lines[:-1]):
        if line.startswith("|") and re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", lines[i + 1].strip()) and \
                (i == 0 or not lines[i - 1].startswith("|")):
            rows = []
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                rows.append(cells(row))
            out.append(([c.strip("` ").lower() for c in cells(line)], rows))
    return out


def cells(row: str) -> list[str]:
    # A `|` inside backticks (`|linear.x|`) is not a cell border.
    parts, depth, cell = [], False, ""
    for ch in row.strip()[1:-1]:
        if ch == "`":
            depth = not depth
        if ch == "|" and not depth:
            parts.append(cell.strip())
            cell = ""
        else:
            cell += ch
    return [*parts, cell.strip()]


def split_top(cell: str) -> list[str]:
    """`cell` split at the commas outside brackets and parentheses."""
    parts, depth, part = [], 0, ""
    for ch in cell:
        depth += ch in "[(" and 1 or ch in "])" and -1 or 0
        if ch == "," and depth == 0:
            parts.append(part.strip())
            part = ""
        else:
            part += ch
    return [p for p in [*parts, part.strip()] if p]


def first_value(text: str):
    """The value a documented default starts with: `0.12 m` -> 0.12, `` `""` `` -> "", `[15]` -> [15]."""
    text = text.strip()
    token = text[1:text.index("`", 1)] if text.startswith("`") else text.split()[0]
    value = yaml.safe_load(token)
    return "" if value is None and token in ('""', "''") else value


def same(documented, declared) -> bool:
    if isinstance(declared, float) and isinstance(documented, int | float) and not isinstance(documented, bool):
        # As printed: 0.785 for pi/4, 0.261799 for 15 deg.
        return documented == pytest.approx(declared, rel=1e-3, abs=1e-9)
    if isinstance(declared, list) and isinstance(documented, list):
        return len(declared) == len(documented) and all(map(same, documented, declared))
    return type(documented) is type(declared) and documented == declared


def documented_rows(executable: str):
    """(file, names, default cell, range cell or None) of every parameter row of the node's tables."""
    for name in DOCS[executable]:
        for header, rows in tables((MSG_NOTES / name).read_text()):
            if header[0] not in ("parameter", "name") or "default" not in header:
                continue
            for row in rows:
                names = re.findall(r"`([^`]+)`", row[0])
                yield name, names, row[header.index("default")], \
                    row[header.index("range")] if "range" in header else None


def expanded(names, specs) -> list[str]:
    """Names with `sensing_<field>` patterns replaced by every parameter they stand for."""
    out = []
    for n in names:
        prefix = n.partition("<")[0]
        out += sorted(s for s in specs if s.startswith(prefix)) if "<" in n else [n]
    return out


def range_text(spec) -> str:
    if spec.choices is not None:
        return ", ".join(spec.choices)
    return "" if spec.low is None else f"{spec.low:g}..{spec.high:g}".replace(f"{2**31 - 1:g}", "2^31-1")


def documented_range(cell: str) -> tuple[str, ...]:
    """The ranges of a range cell, units and remarks dropped: `0.01..60 s` -> ("0.01..60",)."""
    if re.fullmatch(r"[a-z0-9_]+(, [a-z0-9_]+)+", cell):  # choices
        return (cell,)
    return tuple(p.split()[0] if ".." in p else "" for p in split_top(cell)) or ("",)


def check_row(file, names, default_cell, range_cell, specs) -> list[str]:
    problems = []
    names = expanded(names, specs)
    defaults = split_top(default_cell)
    ranges = documented_range(range_cell) if range_cell is not None else None
    for i, name in enumerate(names):
        if name in ROS_OWN:
            continue
        spec = specs[name]
        default = first_value(defaults[i] if len(defaults) == len(names) else defaults[0])
        if not same(default, spec.default):
            problems.append(f"{file}: {name} default {default!r}, declared {spec.default!r}")
        if ranges is not None:
            doc_range = (ranges[i] if len(ranges) == len(names) else ranges[0]).replace("2^31 - 1", "2^31-1")
            if spec.accepts is None and not same_range(doc_range, range_text(spec)):
                problems.append(f"{file}: {name} range {doc_range!r}, declared {range_text(spec)!r}")
    return problems


def same_range(documented: str, declared: str) -> bool:
    if ".." not in documented or ".." not in declared:  # choices, in any order, or no range
        return set(documented.split(", ")) == set(declared.split(", "))
    return all(d == e or same(float(d), float(e)) for d, e in zip(documented.split(".."), declared.split(".."),
                                                                   strict=True) if "^" not in d)


@pytest.mark.parametrize("executable", sorted(NODE_CLASSES))
def test_every_parameter_is_documented_with_its_default_and_range(executable):
    specs = node_specs(executable)
    rows = list(documented_rows(executable))
    documented = {n for _, names, _, _ in rows for n in expanded(names, specs)}
    unknown, undocumented = sorted(documented - set(specs) - ROS_OWN), sorted(set(specs) - documented)
    assert not unknown, f"documented, but {executable} declares no such parameter: {unknown}"
    assert not undocumented, f"declared by {executable}, but in no table of {DOCS[executable]}: {undocumented}"
    problems = [p for row in rows for p in check_row(*row, specs)]
    assert not problems, "\n".join(problems)


def fidelity_value(text: str):
    """A value of the fidelity table: `0.055..0.065 s` -> (0.055, 0.065), `35..45 deg` in rad, `none` -> None."""
    words = text.replace("`", "").split()
    first = words[0]
    if first in ("none", "inf"):
        return None if first == "none" else math.inf
    if first in ("true", "false"):
        return first == "true"
    scale = math.pi / 180.0 if len(words) > 1 and words[1].rstrip(",") == "deg" else 1.0
    values = tuple(float(v) * scale for v in first.split(".."))
    return values if len(values) == 2 else values[0]


def test_the_fidelity_table_gives_each_fields_ideal_and_car_values():
    header, rows = next((h, r) for h, r in tables((MSG_NOTES / "sim.md").read_text()) if h[1:3] == ["ideal", "car"])
    documented = {row[0].strip("`"): (fidelity_value(row[1]), fidelity_value(row[2])) for row in rows}
    declared = {f"{part}.{f.name}": (f.default, getattr(getattr(fidelity.CAR, part), f.name))
                for part, cls in FIDELITY_PARTS.items() for f in dataclasses.fields(cls)}
    assert set(documented) == set(declared)
    for name, (ideal, car) in declared.items():
        assert same_fidelity(documented[name][0], ideal) and same_fidelity(documented[name][1], car), \
            f"{name}: documented {documented[name]}, declared ideal {ideal!r}, car {car!r}"


def same_fidelity(documented, declared) -> bool:
    if isinstance(declared, tuple):
        return isinstance(documented, tuple) and all(map(same_fidelity, documented, declared))
    if isinstance(declared, bool) or declared is None or declared == math.inf:
        return documented == declared
    return documented == pytest.approx(declared, rel=1e-2)  # as printed: 5.24 rad/s for 60 deg / 0.2 s


@pytest.mark.parametrize("executable", sorted(NODE_CLASSES))
def test_config_files_give_values_only_and_comment_out_only_declared_parameters(executable):
    """What a parameter means is said once, by its declaration: a config key carries no comment of its own (a
    section's comment line is fine), and a key left out in a comment (an example) names a declared parameter."""
    specs = node_specs(executable)
    text = (graphs.config_dir() / f"{executable}.yaml").read_text()
    commented = [line.strip() for line in text.splitlines() if re.match(r"\s+[a-z_0-9]+: \S.*\s#", line)]
    assert not commented, f"config/{executable}.yaml: keys with a comment (say it in the declaration): {commented}"
    examples = re.findall(r"^\s+# ([a-z_0-9]+): ", text, re.MULTILINE)
    assert examples == [n for n in examples if n in specs], f"config/{executable}.yaml: examples of no parameter"
