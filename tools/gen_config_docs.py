#!/usr/bin/env python3
"""Regenerate the key tables of docs/configuration.md from src/config_default.toml.

Run from the repository root after `tools/gen_config_default.py`. Each `## `[table]`` section of
the page keeps its hand-written introduction; the `| key | default | meaning |` table under it is
rewritten from the shipped defaults and their comments. A table the page lacks is appended with
the introduction in NEW_INTROS (or a plain one). `tests/docs_links.rs` fails until this is run.
"""
import re

PAGE = "docs/configuration.md"
DEFAULTS = "src/config_default.toml"
NEW_INTROS = {
    "delays": "Every sensor delay in one place, per sender where it differs, each with its source: "
    "the age of a sample at its time stamp, which the estimator subtracts to fuse it at its time "
    "of validity. See [the estimator](estimator.md).",
    "drag": "The multirotor drag model (EKF3's EK3_DRAG_*, PX4's EKF2_BCOEF_*/EKF2_MCOEF): with a "
    "coefficient set, the accelerometer's body x/y specific force is fused as a measure of the "
    "velocity relative to the air, which learns the wind and bounds the drift when GPS is lost. "
    "Off by default, as both autopilots ship it; `mavins calibrate drag FLIGHT.tlog` fits the "
    "coefficients. See [the estimator's sensors](estimator-sensors.md#wind-and-drag).",
}


def parse_defaults(text):
    """[(table, [(key, value or None, meaning)])] in file order."""
    tables, rows, doc = [], None, []
    for line in text.splitlines():
        m = re.match(r"^\[(\w+)\]$", line)
        if m:
            rows = []
            tables.append((m.group(1), rows))
            doc = []
            continue
        if rows is None:
            continue
        unset = re.match(r"^# (\w+) =\s+\(unset by default\)$", line)
        if unset:
            rows.append((unset.group(1), None, " ".join(doc)))
            doc = []
        elif line.startswith("#"):
            doc.append(line.lstrip("#").strip())
        elif " = " in line:
            key, value = line.split(" = ", 1)
            rows.append((key.strip(), value.strip(), " ".join(doc)))
            doc = []
        elif not line.strip():
            pass
    return tables


def render(rows):
    out = ["| key | default | meaning |", "|---|---|---|"]
    for key, value, meaning in rows:
        shown = "unset" if value is None else "`%s`" % value
        out.append("| `%s` | %s | %s |" % (key, shown, meaning.replace("|", "\\|")))
    return out


def main():
    page = open(PAGE).read().split("\n")
    tables = parse_defaults(open(DEFAULTS).read())
    # Split the page into a preamble and sections keyed by table name.
    head, sections, order, cur = [], {}, [], None
    for line in page:
        m = re.match(r"^## `\[(\w+)\]`$", line)
        if m:
            cur = m.group(1)
            sections[cur] = [line]
            order.append(cur)
        elif cur is None:
            head.append(line)
        else:
            sections[cur].append(line)
    out = list(head)
    for name, rows in tables:
        sec = sections.get(name)
        if sec is None:
            sec = ["## `[%s]`" % name, "", NEW_INTROS.get(name, "The `[%s]` table." % name), ""]
        intro = []
        for line in sec:
            if line.startswith("| key |"):
                break
            intro.append(line)
        while intro and not intro[-1].strip():
            intro.pop()
        out += intro + [""] + render(rows) + [""]
    # Sections the defaults no longer have are dropped; keep any trailing prose after the last table.
    open(PAGE, "w").write("\n".join(out).rstrip("\n") + "\n")


if __name__ == "__main__":
    main()
