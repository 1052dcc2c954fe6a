"""Line counts of the Rust core (rust/src) at two commits, split into tests and code, by room.

Usage::

    python3 tools/loc.py                 # d2d49a1 (when the size goal was set) against HEAD
    python3 tools/loc.py OLD NEW         # any two commits; NEW may be "WORKTREE"

A line is a physical line of a ``.rs`` file (blank lines and comments included, as ``wc -l``
counts). Test lines are the ``tests.rs`` files and every ``#[cfg(test)]`` item (the attribute
line, the item and its body, found by brace matching with strings, chars and comments
skipped). A room is the first directory below ``rust/src`` (files directly in it count as
``(root)``). The feature rows name what was added since d2d49a1: whole files (``design/``,
``mhb/ratchet.rs``, ``model/asymmetric.rs``, ``model/jet.rs``, ``math/dual.rs``,
``bindings/design.rs``) and the deadweight and
ratchet parts in other files,
counted as the net lines their merges into main added to the other files of rust/src (code and
tests together, so an estimate: a merge also carries the merged branch's other edits).
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections import defaultdict

OLD_DEFAULT = "d2d49a1"
# The merges that brought the deadweight (static load) and the ratchet branch into main; their
# net lines outside FEATURE_FILES are the feature's parts spread over other files.
FEATURE_MERGES = {"deadweight": ("6c96f30",), "ratchet": ("8b0797a",)}
FEATURE_FILES = (
    "design/",
    "mhb/ratchet.rs",
    "model/asymmetric.rs",
    "model/jet.rs",
    "math/dual.rs",
    "bindings/design.rs",
)
_TOKEN = re.compile(r'//[^\n]*|/\*.*?\*/|"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])\'|[{};]', re.S)


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], check=True, capture_output=True, text=True).stdout


def _files(rev: str) -> dict[str, str]:
    """Path below rust/src -> text, at ``rev`` (or the working tree for "WORKTREE")."""
    if rev == "WORKTREE":
        names = _git("ls-files", "rust/src").split()
        return {
            n[len("rust/src/") :]: open(n, encoding="utf-8").read()
            for n in names
            if n.endswith(".rs")
        }
    names = _git("ls-tree", "-r", "--name-only", rev, "rust/src").split()
    return {n[len("rust/src/") :]: _git("show", f"{rev}:{n}") for n in names if n.endswith(".rs")}


def test_lines(text: str) -> int:
    """Lines of the ``#[cfg(test)]`` items in ``text`` (attribute to closing brace or ``;``)."""
    lines: set[int] = set()
    for at in re.finditer(r"#\[cfg\(test\)\]", text):
        depth = 0
        for tok in _TOKEN.finditer(text, at.end()):
            t = tok.group()
            if t == "{":
                depth += 1
            elif t == "}":
                depth -= 1
            if (t == "}" and depth == 0) or (t == ";" and depth == 0):
                first = text.count("\n", 0, at.start())
                last = text.count("\n", 0, tok.start())
                lines.update(range(first, last + 1))
                break
    return len(lines)


def _split(path: str, text: str) -> tuple[int, int]:
    """(code lines, test lines) of one file."""
    total = text.count("\n") + (0 if text.endswith("\n") or not text else 1)
    tests = total if path.endswith("tests.rs") else test_lines(text)
    return total - tests, tests


def count(rev: str) -> dict[str, tuple[int, int]]:
    """Room -> (code lines, test lines)."""
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for path, text in _files(rev).items():
        room = path.split("/")[0] if "/" in path else "(root)"
        code, tests = _split(path, text)
        out[room][0] += code
        out[room][1] += tests
    return {k: (v[0], v[1]) for k, v in out.items()}


def features(rev: str) -> list[tuple[str, int, int]]:
    """(name, code, tests) of the features added since d2d49a1, at ``rev``."""
    files = _files(rev)
    rows = []
    for f in FEATURE_FILES:
        code = tests = 0
        for path, text in files.items():
            if path == f or (f.endswith("/") and path.startswith(f)):
                c, t = _split(path, text)
                code += c
                tests += t
        rows.append((f, code, tests))
    for name, merges in FEATURE_MERGES.items():
        net = 0
        for merge in merges:
            diff = _git("diff", "--numstat", f"{merge}^1", merge, "--", "rust/src")
            for row in diff.splitlines():
                added, removed, path = row.split("\t")
                rel = path[len("rust/src/") :]
                if not any(
                    rel == f or (f.endswith("/") and rel.startswith(f)) for f in FEATURE_FILES
                ):
                    net += int(added) - int(removed)
        rows.append((f"{name} in other files (net of {'+'.join(merges)})", net, 0))
    return rows


def _row(*cells: object) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def main(argv: list[str]) -> None:
    old = argv[0] if argv else OLD_DEFAULT
    new = argv[1] if len(argv) > 1 else "HEAD"
    a, b = count(old), count(new)
    print(_row("room", *(f"{k} {r}" for k in ("code", "tests", "total") for r in (old, new))))
    print("|---|---:|---:|---:|---:|---:|---:|")
    tot = [0, 0, 0, 0]
    for room in sorted(set(a) | set(b)):
        (ca, ta), (cb, tb) = a.get(room, (0, 0)), b.get(room, (0, 0))
        tot = [tot[0] + ca, tot[1] + cb, tot[2] + ta, tot[3] + tb]
        print(_row(room, ca, cb, ta, tb, ca + ta, cb + tb))
    print(_row("**all**", *tot, tot[0] + tot[2], tot[1] + tot[3]))
    print()
    print(_row(f"added since {OLD_DEFAULT} (at {new})", "code", "tests"))
    print("|---|---:|---:|")
    fcode = ftest = 0
    for name, code, tests in features(new):
        fcode, ftest = fcode + code, ftest + tests
        print(_row(name, code, tests))
    print(_row("**features**", fcode, ftest))
    print()
    rest = tot[1] + tot[3] - fcode - ftest - tot[0] - tot[2]
    print(f"{new} without the features against {old}: {rest:+d} lines")


if __name__ == "__main__":
    main(sys.argv[1:])
