"""The README's Python example runs as pasted, and says what it promises."""
import math
from pathlib import Path
import re
import subprocess
import sys

README = Path(__file__).resolve().parents[1] / 'README.md'


def python_example() -> str:
    blocks = re.findall(r'```python\n(.*?)```', README.read_text(encoding='utf-8'), re.S)
    assert blocks, 'README.md has no ```python example'
    return blocks[0]


def test_example_is_short_enough_to_paste():
    assert len(python_example().strip().splitlines()) <= 15


def test_example_runs_and_prints_a_finite_best_fitness(tmp_path):
    result = subprocess.run([sys.executable, '-c', python_example()], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    match = re.search(r'best fitness (\S+)', result.stdout)
    assert match, result.stdout
    assert math.isfinite(float(match.group(1)))
