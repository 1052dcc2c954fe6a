"""Per-module table of a mutmut 3 run (called by tools/mutation.sh; argument: the staging dir).

Reads mutants/src/qzsfric/*.py.meta (mutmut's result files: exit code per mutant) and prints
killed / survived / timeout / no tests / other per module, as a Markdown table.
"""

import json
import sys
from collections import Counter
from pathlib import Path

# mutmut.stats.status_by_exit_code, grouped
KILLED = {1, 3, 37}
SURVIVED = {0}
TIMEOUT = {36, 24, -24, 152, 255}
NO_TESTS = {5, 33}


def main() -> None:
    stage = Path(sys.argv[1])
    rows = []
    total: Counter[str] = Counter()
    for meta in sorted((stage / "mutants" / "src" / "qzsfric").glob("*.py.meta")):
        codes = json.loads(meta.read_text())["exit_code_by_key"].values()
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
