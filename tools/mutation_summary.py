"""Per-module table of a mutmut 3 run (called by tools/mutation.sh; argument: the staging dir).

Reads mutants/src/qzsfric/*.py.meta (mutmut's result files: exit code per mutant) and prints
killed / survived / timeout / no tests / other per module, as a Markdown table. With
``--survivors`` it lists every surviving mutant with its changed line(s) instead (read from the
mutated copies, much faster than one ``mutmut show`` per mutant).
"""

import ast
import difflib
import json
import sys
import time
from collections import Counter
from pathlib import Path

# mutmut.stats.status_by_exit_code, grouped
KILLED = {1, 3, 37}
SURVIVED = {0}
TIMEOUT = {36, 24, -24, 152, 255}
NO_TESTS = {5, 33}


def _codes(meta: Path) -> dict[str, int | None]:
    """Exit code per mutant; retried when mutmut is rewriting the file of a running campaign."""
    for _ in range(20):
        try:
            return json.loads(meta.read_text())["exit_code_by_key"]
        except json.JSONDecodeError:
            time.sleep(0.1)
    return json.loads(meta.read_text())["exit_code_by_key"]


def _functions(path: Path) -> dict[str, str]:
    """Source of every (method) definition in a mutated module, by its mangled name."""
    text = path.read_text()
    lines = text.splitlines()
    out = {}
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[node.name] = "\n".join(lines[node.lineno - 1 : node.end_lineno])
    return out


def survivors(stage: Path) -> None:
    for meta in sorted((stage / "mutants" / "src" / "qzsfric").glob("*.py.meta")):
        codes = _codes(meta)
        alive = [k for k, v in codes.items() if v == 0]
        if not alive:
            continue
        funcs = _functions(meta.with_suffix(""))
        for key in alive:
            name = key.rsplit(".", 1)[1]
            orig = funcs.get(name.split("__mutmut_")[0] + "__mutmut_orig", "").splitlines()
            mut = funcs.get(name, "").splitlines()
            diff = [
                d
                for d in difflib.unified_diff(orig[1:], mut[1:], lineterm="", n=0)
                if d[:1] in "+-" and not d.startswith(("+++", "---"))
            ]
            print(f"{key}")
            for d in diff:
                print(f"    {d[0]} {d[1:].strip()}")


def main() -> None:
    stage = Path(sys.argv[1])
    if "--survivors" in sys.argv[2:]:
        survivors(stage)
        return
    rows = []
    total: Counter[str] = Counter()
    for meta in sorted((stage / "mutants" / "src" / "qzsfric").glob("*.py.meta")):
        codes = _codes(meta).values()
        c: Counter[str] = Counter()
        for code in codes:
            if code is None:
                c["not checked"] += 1
            elif code in KILLED:
                c["killed"] += 1
            elif code in SURVIVED:
                c["survived"] += 1
            elif code in TIMEOUT:
                c["timeout"] += 1
            elif code in NO_TESTS:
                c["no tests"] += 1
            else:
                c["other"] += 1
        c["total"] = len(codes)
        if c["total"]:
            rows.append((meta.name.removesuffix(".py.meta"), c))
            total.update(c)
    cols = ["total", "killed", "survived", "timeout", "no tests", "not checked", "other"]
    print("| module | " + " | ".join(cols) + " |")
    print("|---|" + "---:|" * len(cols))
    for name, c in [*rows, ("**all**", total)]:
        print(f"| {name} | " + " | ".join(str(c[k]) for k in cols) + " |")


if __name__ == "__main__":
    main()
