"""The README's code runs as written, and its test command is the one CI runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_python_blocks_run_as_written():
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert blocks, "README has no python block"
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})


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
