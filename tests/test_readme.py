"""The README's code runs as written (docs that hold today's truth)."""

import re
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
BLOCKS = re.findall(r"```python\n(.*?)```", README, re.S)


@pytest.mark.parametrize("block", BLOCKS, ids=[f"block{k}" for k in range(len(BLOCKS))])
def test_readme_python_block_runs(block, capsys):
    exec(compile(block, "README.md", "exec"), {})


def test_readme_has_python_blocks_and_the_two_quickstart_commands():
    assert len(BLOCKS) >= 2
    assert 'pip install . && restaurant-marl evaluate' in README
    assert 'pip install ".[test]" && python -m pytest' in README
