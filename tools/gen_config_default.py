#!/usr/bin/env python3
"""Regenerate src/config_default.toml from the `///` docs and `Default` impls of the config
structs. Run from the repository root after changing a setting; the unit test
`config::tests::shipped_default_file_equals_code_defaults` fails until you do."""
import re

SECTIONS = [
    ("src/filter/config.rs", "FilterConfig", "filter"),
    ("src/filter/timing.rs", "Delays", "delays"),
    ("src/filter/config.rs", "DragConfig", "drag"),
    ("src/link/decode/mod.rs", "DecodeConfig", "decode"),
    ("src/output.rs", "OutputConfig", "output"),
    ("src/config/daemon.rs", "DaemonConfig", "daemon"),
]
CONSTS = {"STANDARD_GRAVITY": 9.80665}


def toml_value(expr):
    expr = expr.strip()
    if expr == "None":
        return None
    if expr == "Vec::new()":
        return "[]"
    m = re.match(r"Some\((.+)\)$", expr)
    if m:
        return toml_value(m.group(1))
    m = re.match(r"\w+::(\w+)$", expr)
    if m:  # enum variant → snake/lower case string
        return '"' + re.sub(r"(?<!^)([A-Z])", r"_\1", m.group(1)).lower() + '"'
    if re.search(r"[A-Z_]{3,}", expr):
        return repr(eval(expr, {}, CONSTS))
    return expr.replace("_", "") if re.match(r"^[\d_.eE+-]+$", expr) else expr


def section(path, struct, table):
    src = open(path).read()
    body = src[src.index("pub struct " + struct):]
    body = body[: body.index("\n}\n")]
    dflt = src[src.index("impl Default for " + struct):]
    dflt = dflt[: dflt.index("\n    }\n}")]
    out, doc = ["[%s]" % table], []
    skip = False
    for line in body.split("\n")[1:]:
        l = line.strip()
        if l == "#[serde(skip)]":  # filled in by the program, not a setting of this table
            skip, doc = True, []
            continue
        if l.startswith("///"):
            doc.append(l[3:].strip())
            continue
        m = re.match(r"pub (\w+): (.+),", l)
        if not m:
            continue
        name = m.group(1)
        if skip:
            skip = False
            continue
        d = re.search(r"\n\s+%s: (.+?),\n" % name, dflt)
        val = toml_value(d.group(1)) if d else None
        out.append("")
        out += ["# " + x for x in doc]
        doc = []
        out.append(f"# {name} =   (unset by default)" if val is None else f"{name} = {val}")
    return out


lines = ["# mavins configuration: every setting with its default. A file need only name what it changes.", ""]
for s in SECTIONS:
    lines += section(*s) + [""]
open("src/config_default.toml", "w").write("\n".join(lines))
