#!/usr/bin/env python3
"""Size and design rules of ARCHITECTURE.md: no source file in crates/*/src over 700 lines (test
files, i.e. `tests.rs` submodules and `tests/` folders, excepted) and no function over 120 lines;
no file under crates/landfix/src/cmd over 200 lines and no circle between the cmd modules; no
`impl Engine` outside landfix-core's engine/mod.rs and no `kf_mut` anywhere in the engine.

Function length is measured from the `fn` line to its closing brace, after blanking strings,
chars and comments so braces inside them do not count. Exits non-zero naming every offender."""
import pathlib, re, sys

MAX_FILE, MAX_FN = 700, 120
ROOT = pathlib.Path(__file__).resolve().parent.parent


def blank(src: str) -> str:
    out, i, n = [], 0, len(src)
    while i < n:
        c = src[i]
        if src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i)); i = j
        elif src.startswith("/*", i):
            j = src.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", src[i:j])); i = j
        elif c == "r" and re.match(r'r#*"', src[i:i + 10]) and (i == 0 or not (src[i-1].isalnum() or src[i-1] == "_")):
            m = re.match(r'r(#*)"', src[i:])
            end = '"' + m.group(1)
            j = src.find(end, i + len(m.group(0)))
            j = n if j < 0 else j + len(end)
            out.append(re.sub(r"[^\n]", " ", src[i:j])); i = j
        elif c == '"':
            j = i + 1
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            out.append(re.sub(r"[^\n]", " ", src[i:j + 1])); i = j + 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", src[i:i + 4]) or src.startswith("'\\u{", i):
            j = src.find("'", i + 1 if src[i+1] != "\\" else i + 3)
            out.append(" " * (j + 1 - i)); i = j + 1
        else:
            out.append(c); i += 1
    return "".join(out)


def functions(code: str):
    for m in re.finditer(r"\bfn\s+([A-Za-z_][A-Za-z0-9_]*)", code):
        # The body starts at the first `{` after the signature, unless a `;` comes first
        # (a declaration in a trait).
        k = m.end()
        while k < len(code) and code[k] not in "{;":
            k += 1
        if k >= len(code) or code[k] == ";":
            continue
        depth, j = 0, k
        while j < len(code):
            if code[j] == "{":
                depth += 1
            elif code[j] == "}":
                depth -= 1
                if depth == 0:
                    break
            j += 1
        start = code.count("\n", 0, m.start()) + 1
        end = code.count("\n", 0, j) + 1
        yield m.group(1), start, end - start + 1


bad = []
for f in sorted(ROOT.glob("crates/*/src/**/*.rs")):
    rel = f.relative_to(ROOT)
    if f.name == "tests.rs" or "tests" in rel.parts[3:-1]:
        continue
    src = f.read_text()
    lines = src.count("\n")
    if lines > MAX_FILE:
        bad.append(f"{rel}: {lines} lines (max {MAX_FILE})")
    for name, start, length in functions(blank(src)):
        if length > MAX_FN:
            bad.append(f"{rel}:{start}: fn {name} is {length} lines (max {MAX_FN})")

# The CLI is thin: every cmd file at most MAX_CMD lines, and its modules import each other
# without a circle (`super::NAME` / `crate::cmd::NAME` edges between top-level cmd modules).
MAX_CMD = 200
cmd = ROOT / "crates/landfix/src/cmd"
edges = {}
for f in sorted(cmd.glob("**/*.rs")):
    rel = f.relative_to(ROOT)
    src = f.read_text()
    if f.name != "tests.rs" and src.count("\n") > MAX_CMD:
        bad.append(f"{rel}: {src.count(chr(10))} lines (max {MAX_CMD} under cmd/)")
    parts = f.relative_to(cmd).parts
    me = parts[0].removesuffix(".rs")
    if me == "mod":
        continue
    code = blank(src)
    # From a file inside a cmd folder (cmd/NAME/x.rs), `super::` is NAME itself.
    pat = r"\bcrate::cmd::(\w+)" if len(parts) > 1 else r"\b(?:super|crate::cmd)::(\w+)"
    for m in re.finditer(pat, code):
        if m.group(1) != me:
            edges.setdefault(me, set()).add(m.group(1))


def cycle_from(node, path, seen):
    for nxt in sorted(edges.get(node, ())):
        if nxt in path:
            return path[path.index(nxt):] + [nxt]
        if nxt not in seen:
            seen.add(nxt)
            c = cycle_from(nxt, path + [nxt], seen)
            if c:
                return c
    return None


for start in sorted(edges):
    c = cycle_from(start, [start], {start})
    if c:
        bad.append("crates/landfix/src/cmd: modules import each other: " + " -> ".join(c))
        break

# The engine is one module: its stages own their filters and their state.
eng = ROOT / "crates/landfix-core/src"
for f in sorted(eng.glob("**/*.rs")):
    rel = f.relative_to(ROOT)
    code = blank(f.read_text())
    if f != eng / "engine/mod.rs":
        for m in re.finditer(r"\bimpl(?:<[^>]*>)?\s+Engine\b", code):
            line = code.count("\n", 0, m.start()) + 1
            bad.append(f"{rel}:{line}: `impl Engine` outside engine/mod.rs")
    if "engine" in rel.parts:
        for m in re.finditer(r"\bkf_mut\b", code):
            line = code.count("\n", 0, m.start()) + 1
            bad.append(f"{rel}:{line}: `kf_mut` in the engine (stages do not hand out filters)")

for b in bad:
    print(b)
sys.exit(1 if bad else 0)
