"""The README's Python example runs as pasted, and says what it promises; the README stays
what a user reads first (short, the two quick-start commands, every command), and the ROS
and Ray operations it points to are in docs/ros.md and docs/ray.md."""
import ast
import math
from pathlib import Path
import re
import subprocess
import sys

REPO = Path(__file__).resolve().parents[1]
README = REPO / 'README.md'
DOCS = REPO / 'docs'


def python_example() -> str:
    blocks = re.findall(r'```python\n(.*?)```', README.read_text(encoding='utf-8'), re.S)
    assert blocks, 'README.md has no ```python example'
    return blocks[0]


def _section(text: str, title: str) -> str:
    match = re.search(rf'^## {re.escape(title)}\n(.*?)(?=^## |\Z)', text, re.S | re.M)
    assert match, f'no "## {title}" section'
    return match.group(1)


def test_example_is_short_enough_to_paste():
    assert len(python_example().strip().splitlines()) <= 15


def test_example_runs_and_prints_a_finite_best_fitness(tmp_path):
    result = subprocess.run([sys.executable, '-c', python_example()], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    match = re.search(r'best fitness (\S+)', result.stdout)
    assert match, result.stdout
    assert math.isfinite(float(match.group(1)))


def test_the_readme_is_short_and_its_quick_start_is_the_two_commands():
    text = README.read_text(encoding='utf-8')
    assert len(text.splitlines()) <= 160, 'README.md: keep it to about 150 lines'
    block = re.search(r'```bash\n(.*?)```', _section(text, 'Quick start'), re.S)
    assert block, 'the quick start has no ```bash block'
    commands = [line.split('#')[0].strip() for line in block.group(1).splitlines()]
    assert [c for c in commands if c] == ['make evolve', 'make test']


def test_the_commands_table_lists_every_console_script():
    scripts = []
    for node in ast.walk(ast.parse((REPO / 'setup.py').read_text(encoding='utf-8'))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and re.match(r'lowg-\w+ = ', node.value):
            scripts.append(node.value.split(' = ')[0])
    table = _section(README.read_text(encoding='utf-8'), 'Commands')
    assert scripts and [s for s in scripts if f'`{s}`' not in table] == []


def test_the_ros_and_ray_operations_are_in_the_docs_the_readme_links():
    text = README.read_text(encoding='utf-8')
    ros = (DOCS / 'ros.md').read_text(encoding='utf-8')
    ray = (DOCS / 'ray.md').read_text(encoding='utf-8')
    assert '(docs/ros.md)' in text and '(docs/ray.md)' in text
    for moved in ('~/episode_result', 'effort_controller/commands', 'fastdds shm clean',
                  'lowg-record --genome', '--ros-args -r __ns:='):
        assert moved in ros, f'docs/ros.md: {moved!r}'
    for moved in ('--ray local', '--ray auto', 'ray start --head',
                  'lowg_evolution.tools.ray_bench', 'lowg-study run STUDY.yaml'):
        assert moved in ray, f'docs/ray.md: {moved!r}'
