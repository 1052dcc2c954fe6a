"""The README's code runs as written, prints what its comments say, and its test command is the
one CI runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"```python\n(.*?)```", README, flags=re.S)


def _expected_prints(code):
    """The output each top-level print line of a README block is documented to produce: its
    trailing comment (the part after the last "->" if there is one), or, with no trailing
    comment, the comment lines right below it (one per output line, after "# ")."""
    lines = code.splitlines()
    out = []
    for i, line in enumerate(lines):
        if not line.startswith("print("):
            continue
        if "  # " in line:
            comment = line.rsplit("  # ", 1)[1]
            out.append(comment.rsplit("->", 1)[1].strip() if "->" in comment else comment)
            continue
        below = []
        for nxt in lines[i + 1 :]:
            if not nxt.startswith("#"):
                break
            below.append(nxt[2:])
        assert below, f"README print without its documented output: {line}"
        out.append("\n".join(below))
    return out


def test_python_blocks_run_as_written_and_print_what_the_readme_shows():
    assert BLOCKS, "README has no python block"
    n_checked = 0
    for code in BLOCKS:
        printed = []

        def capture(*args, sep=" ", end="\n", printed=printed):
            printed.append(sep.join(str(a) for a in args))

        exec(compile(code, "README.md", "exec"), {"__name__": "__readme__", "print": capture})
        expected = _expected_prints(code)
        assert len(printed) == len(expected), (printed, expected)
        for got, want in zip(printed, expected, strict=True):
            # exact text: the README's numbers are rounded by the code itself
            assert got.rstrip() == want.rstrip(), f"README shows {want!r}, the code prints {got!r}"
            n_checked += 1
    assert n_checked >= 6


def test_setup_commands_match_ci():
    bash = re.findall(r"```bash\n(.*?)```", README, flags=re.S)
    commands = [b.strip() for b in bash]
    assert "pip install . && qzsfric reproduce --out qzsfric-out" in commands
    test_cmd = "pip install '.[test]' && python3 -m pytest"
    assert test_cmd in commands
    ci = (ROOT / ".ci" / "run").read_text()
    assert test_cmd in ci.splitlines()


def test_gallery_images_exist():
    for path in re.findall(r"\]\((docs/gallery/[^)]+)\)", README):
        assert (ROOT / path).stat().st_size > 1000, path
