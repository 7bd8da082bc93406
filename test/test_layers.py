"""The import graph keeps the layers one-way (issue 12, BRIEF decision 3).

Every module of the three packages is parsed (ast; imports inside functions count too,
a lazy import is still an import) and the graph must say:

- no cycle between the packages: ``lowg_rover_sim`` imports neither
  ``lowg_snn_controller`` nor ``lowg_evolution``; ``lowg_snn_controller`` imports nothing
  of ``lowg_evolution``, and of ``lowg_rover_sim`` only its mujoco-free modules
  (:data:`CONTROLLER_MAY_USE`), never mujoco or gymnasium itself;
- the sim core (model, tasks, vec env, physics, kernels) and the controller core (every
  controller module but the node) reach, through all their imports, no controller or
  evolution code (the sim's) and no rclpy or ROS message package (both);
- in a Python where ``import mujoco`` and ``import gymnasium`` fail, every controller
  module (the node included; rclpy is there) and the sim modules it uses import; and
  importing a package loads neither mujoco nor gymnasium.

Each failure names the module, the file and line of the import, and what it imports.
"""
import ast
import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
SIM, CONTROLLER, EVOLUTION = 'lowg_rover_sim', 'lowg_snn_controller', 'lowg_evolution'
PACKAGES = (SIM, CONTROLLER, EVOLUTION)
BASE = f'{SIM}.base'
#: the base layer (``lowg_rover_sim.base``): the plumbing the sim and the controller stand on
BASE_MODULES = ('typed_config', 'cli', 'node_runner', 'spin', 'resources', 'node_parameters',
                'ros_parameters', 'atomic_write', 'process_signals')
#: the modules of lowg_rover_sim that import no mujoco or gymnasium: all a controller may use
#: (the rover's spec and its config, and the base)
CONTROLLER_MAY_USE = ('spec', 'config', 'base', *(f'base.{m}' for m in BASE_MODULES))
#: the sim core of issue 12: model, tasks, vec env, physics, kernels (and the spec)
SIM_CORE = ('spec', 'rover_model', 'task_base', 'rover_task', 'benchmark_tasks', 'tasks',
            'vec_env', 'gym_env', 'physics', 'physics_kernels', 'rover_kernels')
#: the controller modules that may import rclpy: the node and its command
CONTROLLER_NODE = (f'{CONTROLLER}.controller_node', f'{CONTROLLER}.controller_main')
ROS_PACKAGES = ('rclpy', 'rosidl_runtime_py', 'builtin_interfaces', 'std_msgs', 'std_srvs',
                'sensor_msgs', 'geometry_msgs', 'nav_msgs', 'rosgraph_msgs', 'tf2_msgs',
                'rcl_interfaces')
HEAVY = ('mujoco', 'gymnasium')


def _module_files() -> dict[str, Path]:
    """Every module of the three packages, by dotted name."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob('*.py')):
            parts = path.relative_to(REPO).with_suffix('').parts
            if '__pycache__' in parts:
                continue
            name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
            modules[name] = path
    return modules


MODULES = _module_files()


def _lazy_names(package: str) -> dict[str, str]:
    """A package's ``_LAZY = {attribute: submodule}`` (its ``__getattr__`` imports it)."""
    path = MODULES.get(package)
    if path is None:
        return {}
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == '_LAZY' for t in node.targets):
            return ast.literal_eval(node.value)
    return {}


def _is_package(name: str) -> bool:
    return name in MODULES and MODULES[name].name == '__init__.py'


class Import:
    """One import statement's target: ``module`` (dotted) from ``source`` at ``line``."""

    def __init__(self, source: str, line: int, module: str, text: str):
        self.source, self.line, self.module, self.text = source, line, module, text

    def where(self) -> str:
        return f'{MODULES[self.source].relative_to(REPO)}:{self.line} `{self.text}`'


def _imports_of(name: str) -> list[Import]:
    """What module ``name`` imports, anywhere in it, as absolute dotted names (a ``from X
    import y`` is ``X.y`` where that is a module, else ``X``, or the submodule that a
    package's lazy ``y`` loads)."""
    path = MODULES[name]
    source = path.read_text(encoding='utf-8')
    lines = source.splitlines()
    package = name if _is_package(name) else name.rpartition('.')[0]
    found = []
    for node in ast.walk(ast.parse(source, str(path))):
        text = lines[node.lineno - 1].strip() if hasattr(node, 'lineno') else ''
        if isinstance(node, ast.Import):
            found += [Import(name, node.lineno, alias.name, text) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')
                base = base[:len(base) - node.level + 1]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            lazy = _lazy_names(target)
            for alias in node.names:
                if f'{target}.{alias.name}' in MODULES:
                    found.append(Import(name, node.lineno, f'{target}.{alias.name}', text))
                elif alias.name in lazy:
                    found.append(Import(name, node.lineno, f'{target}.{lazy[alias.name]}',
                                        text))
                else:
                    found.append(Import(name, node.lineno, target, text))
    return found


IMPORTS = {name: _imports_of(name) for name in MODULES}


def _top(module: str) -> str:
    return module.split('.')[0]


def _reach(start: str) -> dict[str, list[Import]]:
    """Every module ``start`` imports at any depth (with the parent packages an import
    runs), each with the chain of imports that leads there."""
    chains = {start: []}
    todo = [start]
    while todo:
        current = todo.pop()
        for imp in IMPORTS.get(current, ()):
            parts = imp.module.split('.')
            for k in range(1, len(parts) + 1):
                target = '.'.join(parts[:k])
                if target not in chains:
                    chains[target] = chains[current] + [imp]
                    if target in MODULES:
                        todo.append(target)
    return chains


def _chain(imports: list[Import]) -> str:
    return ' -> '.join(imp.where() for imp in imports)


def _crossings(module: str, outside) -> list[str]:
    """Where the imports of ``module`` (at any depth) first step ``outside`` the layer:
    each such import with the chain that leads to it."""
    return [f'{target}, through {_chain(chain)}' for target, chain in _reach(module).items()
            if outside(target) and not outside(chain[-1].source)]


def test_the_layers_are_where_the_test_looks():
    """The lists below name modules that exist (a rename must update this test)."""
    missing = [f'{SIM}.{m}' for m in SIM_CORE + CONTROLLER_MAY_USE if f'{SIM}.{m}' not in MODULES]
    missing += [m for m in CONTROLLER_NODE if m not in MODULES]
    assert not missing, f'modules named by test_layers.py do not exist: {missing}'


def test_no_cycle_between_the_packages():
    edges = {}
    for name, imports in IMPORTS.items():
        for imp in imports:
            if _top(imp.module) in PACKAGES and _top(imp.module) != _top(name):
                edges.setdefault((_top(name), _top(imp.module)), imp)
    cycles = [f'{a} <-> {b}: {edges[a, b].where()} imports {edges[a, b].module}, and '
              f'{edges[b, a].where()} imports {edges[b, a].module}'
              for a, b in edges if (b, a) in edges and a < b]
    assert not cycles, 'import cycles between the packages:\n' + '\n'.join(cycles)


def test_the_base_is_the_bottom_layer():
    """lowg_rover_sim.base imports nothing else of the project, and every module of it is
    named in BASE_MODULES (a new plumbing module goes there, visibly)."""
    wrong = [f'{imp.where()} imports {imp.module}'
             for name, imports in IMPORTS.items() if name == BASE or name.startswith(BASE + '.')
             for imp in imports if _top(imp.module) in PACKAGES
             and not (imp.module == BASE or imp.module.startswith(BASE + '.'))]
    assert not wrong, 'the base layer imports the layers above it:\n' + '\n'.join(wrong)
    unnamed = sorted(set(m for m in MODULES if m.startswith(BASE + '.'))
                     - {f'{BASE}.{m}' for m in BASE_MODULES})
    assert not unnamed, f'base modules missing from BASE_MODULES: {unnamed}'


def test_the_simulator_imports_no_controller_and_no_evolution():
    wrong = [f'{imp.where()} imports {imp.module}'
             for name, imports in IMPORTS.items() if _top(name) == SIM
             for imp in imports if _top(imp.module) in (CONTROLLER, EVOLUTION)]
    assert not wrong, ('lowg_rover_sim must import neither lowg_snn_controller nor '
                       'lowg_evolution (tools that need both go to lowg_evolution.tools):\n'
                       + '\n'.join(wrong))


def test_the_controller_imports_no_evolution_and_only_the_mujoco_free_sim():
    allowed = {SIM} | {f'{SIM}.{m}' for m in CONTROLLER_MAY_USE}
    wrong = []
    for name, imports in IMPORTS.items():
        if _top(name) != CONTROLLER:
            continue
        for imp in imports:
            if _top(imp.module) == EVOLUTION:
                wrong.append(f'{imp.where()} imports {imp.module} (evolution code)')
            elif _top(imp.module) == SIM and imp.module not in allowed:
                wrong.append(f'{imp.where()} imports {imp.module} (not one of the '
                             f'mujoco-free {", ".join(sorted(allowed))})')
            elif _top(imp.module) in HEAVY:
                wrong.append(f'{imp.where()} imports {imp.module}')
    assert not wrong, 'lowg_snn_controller reaches outside its layer:\n' + '\n'.join(wrong)


@pytest.mark.parametrize('module', [f'{SIM}.{m}' for m in SIM_CORE])
def test_the_sim_core_reaches_no_controller_evolution_or_ros(module):
    if module not in MODULES:
        pytest.fail(f'{module} does not exist')
    def outside(name):
        return _top(name) in (CONTROLLER, EVOLUTION) + ROS_PACKAGES

    wrong = _crossings(module, outside)
    assert not wrong, f'{module} (sim core) reaches:\n' + '\n'.join(wrong)


@pytest.mark.parametrize('module', sorted(m for m in MODULES
                                          if _top(m) == CONTROLLER and m not in CONTROLLER_NODE))
def test_the_controller_core_reaches_no_ros_and_no_simulator(module):
    allowed = {SIM} | {f'{SIM}.{m}' for m in CONTROLLER_MAY_USE}

    def outside(name):
        return (_top(name) in ROS_PACKAGES + HEAVY + (EVOLUTION,)
                or (_top(name) == SIM and name not in allowed))

    wrong = _crossings(module, outside)
    assert not wrong, f'{module} (controller core) reaches:\n' + '\n'.join(wrong)


_BLOCKED_IMPORTS = r"""
import importlib, json, sys, traceback
repo = sys.argv[1]
for heavy in ('mujoco', 'gymnasium'):
    sys.modules[heavy] = None  # "import mujoco" now raises ImportError
results = {}
for name in sys.argv[2:]:
    try:
        importlib.import_module(name)
    except Exception as error:  # noqa: BLE001 - each failure is reported, not raised
        frames = [f for f in traceback.extract_tb(error.__traceback__)
                  if f.filename.startswith(repo)]
        chain = ' -> '.join(f'{f.filename[len(repo) + 1:]}:{f.lineno} `{f.line}`'
                            for f in frames)
        results[name] = f'{type(error).__name__}: {error}; through {chain}'
    else:
        results[name] = None
print(json.dumps(results))
"""

MUJOCO_FREE = sorted([m for m in MODULES if _top(m) == CONTROLLER]
                     + [f'{SIM}.{m}' for m in CONTROLLER_MAY_USE if f'{SIM}.{m}' in MODULES])


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter in the repository root (its packages first)."""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([sys.executable, '-c', code, *args], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope='module')
def blocked_imports() -> dict:
    done = _python(_BLOCKED_IMPORTS, str(REPO), *MUJOCO_FREE)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize('module', MUJOCO_FREE)
def test_imports_with_mujoco_and_gymnasium_unavailable(blocked_imports, module):
    assert blocked_imports[module] is None, (
        f'{module} does not import without mujoco and gymnasium: {blocked_imports[module]}')


@pytest.mark.parametrize('package', PACKAGES)
def test_importing_a_package_loads_neither_mujoco_nor_gymnasium(package):
    code = (f'import sys, json, {package}; '
            f'print(json.dumps([m for m in {list(HEAVY)!r} if m in sys.modules]))')
    done = _python(code)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout.strip().splitlines()[-1])
    assert loaded == [], f'import {package} loads {", ".join(loaded)}'
