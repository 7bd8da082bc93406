"""Defaults and name lists written once (issue 20): a scan of the ``lowg_*`` sources'
syntax trees (docstrings left out, they may cite a name).

- the default task ``'moon'`` is written only as ``spec.DEFAULT_TASK``, and no other world
  name of ``config/worlds.yaml`` is written in code at all;
- the episode length 1000 only as ``config.DEFAULT_EPISODE_STEPS`` (the other int 1000 is
  CMA-ES' genome size above which it goes diagonal, another quantity);
- no literal tuple, list, set or dict lists two world names, two architectures or three
  optimizers but the architectures' registry (``policy.ARCHITECTURES``); the optimizers'
  (``optimizers._OPTIMIZERS``) lists classes, and each name is written once, as its
  class's ``name`` (and the default's, ``optimizers.DEFAULT_OPTIMIZER``): what an
  algorithm re-tests is its class's property (``holds_population``), not a list of names.
"""
import ast
from pathlib import Path

from lowg_evolution import optimizers
from lowg_rover_sim.config import variant_names, world_names
from lowg_snn_controller.policy import ARCHITECTURES

REPO = Path(__file__).resolve().parents[1]


def _code_constants_and_collections():
    for path in sorted(REPO.glob('lowg_*/**/*.py')):
        tree = ast.parse(path.read_text(encoding='utf-8'))
        docstrings = {id(statement.value) for node in ast.walk(tree)
                      if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef,
                                           ast.AsyncFunctionDef))
                      for statement in node.body
                      if isinstance(statement, ast.Expr)
                      and isinstance(statement.value, ast.Constant)}
        where = str(path.relative_to(REPO))
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and id(node) not in docstrings:
                yield where, node.lineno, 'constant', node.value
            elif isinstance(node, (ast.Tuple, ast.List, ast.Set)):
                yield where, node.lineno, 'collection', _strings(node.elts)
            elif isinstance(node, ast.Dict):
                yield where, node.lineno, 'collection', _strings(node.keys)


def _strings(nodes):
    return {n.value for n in nodes if isinstance(n, ast.Constant) and isinstance(n.value, str)}


def test_defaults_and_name_lists_are_written_once():
    worlds = set(world_names()) | set(variant_names())
    found = {'moon': [], 'other worlds': [], '1000': [], 'worlds': [], 'archs': [],
             'algos': [], 'algo names': []}
    for where, line, kind, value in _code_constants_and_collections():
        at = f'{where}:{line}'
        if kind == 'constant':
            if value == 'moon':
                found['moon'].append(at)
            elif isinstance(value, str) and value in worlds:
                found['other worlds'].append(at)
            elif type(value) is int and value == 1000:
                found['1000'].append(where)
            elif isinstance(value, str) and value in optimizers.names():
                found['algo names'].append((value, where))
            continue
        if len(value & worlds) >= 2:
            found['worlds'].append(at)
        if len(value & set(ARCHITECTURES)) >= 2:
            found['archs'].append(where)
        if len(value & set(optimizers.names())) >= 3:
            found['algos'].append(where)
    assert [at.split(':')[0] for at in found['moon']] == ['lowg_rover_sim/spec.py'], found
    assert found['other worlds'] == [] and found['worlds'] == [], found
    assert sorted(found['1000']) == ['lowg_evolution/optimizers/cmaes.py',
                                     'lowg_rover_sim/config.py'], found
    assert found['archs'] == ['lowg_snn_controller/policy.py'], found
    assert found['algos'] == [], found
    assert sorted(found['algo names']) == sorted(
        [(name, f'lowg_evolution/optimizers/{name}.py') for name in optimizers.names()]
        + [(optimizers.DEFAULT_OPTIMIZER, 'lowg_evolution/optimizers/__init__.py')]), found
