"""The README's "Extending it", done: a world, an optimizer and a neuron model, each added
in one place, then evolved for two generations with a tiny population (issue 20).

In a temporary copy of the three packages, ``config/`` and ``urdf/`` (the source tree is left
alone), with nothing else changed:

- a world: one line in the copy's ``config/worlds.yaml`` (``titan``, 1.35 m/s^2);
- an optimizer: one file (``lowg_evolution/optimizers/hill.py``: a hill climber, an
  ``Optimizer`` subclass and its hyperparameter dataclass) plus one entry in the
  registry table (``_OPTIMIZERS`` in ``lowg_evolution/optimizers/__init__.py``: its line
  and the import of its two classes);
- a neuron model: one file (``lowg_snn_controller/quadratic_neuron.py``: a
  ``NeuronModel`` subclass and its settings dataclass) plus one entry in
  ``NEURON_MODELS`` (``lowg_snn_controller/neuron_registry.py``);

then ``lowg-evolve`` runs each (``--task titan``; ``--algo hill --hyper sigma=0.1``;
``--controller snn.neuron_model=quadratic``) for two generations. Beside it, the world
through the public API alone: a worlds file that ``$LOWG_WORLDS`` names.
"""
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import textwrap

import pytest

from lowg_evolution.evolve_cli import main
from lowg_rover_sim.config import WORLDS_ENV

REPO = Path(__file__).resolve().parents[2]
TINY = ['--population', '4', '--episodes', '1', '--epoch', '1', '--retest-episodes', '1',
        '--final-episodes', '2', '--steps', '20', '--generations', '2', '--threads', '1',
        '--no-progress']

HILL = '''\
"""A hill climber (not in the thesis): the extension test's optimizer."""
from __future__ import annotations

import dataclasses

import numpy as np

from lowg_rover_sim.base.typed_config import check_types

from .base import argbest, check_real, load_array, Optimizer


@dataclasses.dataclass(frozen=True)
class HillHyper:
    """Hill climber hyperparameters."""

    sigma: float = 0.05
    """Std of the Gaussian steps around the incumbent, > 0."""

    def __post_init__(self) -> None:
        check_types(self)
        object.__setattr__(self, 'sigma', check_real('hill: sigma', self.sigma,
                                                     positive=True))

    def check(self, dim: int, population: int) -> None:
        pass


class Hill(Optimizer):
    """Every generation: the incumbent plus Gaussian steps; the best becomes the incumbent."""

    name = 'hill'

    def __init__(self, dim, population, hyper, seed, initial_population=None):
        super().__init__(dim, population, hyper, seed)
        self._x = (self._rng.standard_normal((population, dim)) if initial_population
                   is None else np.array(initial_population))
        self._f = np.full(population, np.nan)

    def _ask(self):
        if self.generation == 0:
            return self._x.copy(), np.full(self.population, np.nan)
        steps = self.hyper.sigma * self._rng.standard_normal((self.population - 1, self.dim))
        best = self._x[argbest(self._f)]
        return np.vstack([best, best + steps]), np.full(self.population, np.nan)

    def _tell(self, fitness):
        self._x, self._f = self._pending.copy(), fitness.copy()

    def current(self):
        return self._x.copy(), self._f.copy()

    def _set_current_fitness(self, fitness):
        self._f = fitness.copy()

    @property
    def best(self):
        return self._best_of(self._x, self._f)

    def _state(self):
        return {'x': self._x.copy(), 'f': self._f.copy()}

    def _load_state(self, d):
        self._x = load_array(d, 'x').reshape(self.population, self.dim)
        self._f = load_array(d, 'f').reshape(self.population)
'''

QUADRATIC = '''\
"""A quadratic integrate-and-fire neuron: the extension test's neuron model."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .neurons import NeuronModel
from .sections import Range, Section


@dataclass(frozen=True)
class QuadraticRanges(Section):
    """A range per evolved parameter."""

    gain: Range
    """Factor on v^2."""
    threshold: Range
    """Spike (and v = 0) when v reaches it."""


@dataclass(frozen=True)
class QuadraticConfig(Section):
    """v = v + gain * v^2 + I; spike and v = 0 if v >= threshold."""

    bounds: QuadraticRanges = field(default_factory=lambda: QuadraticRanges(
        gain=(0.0, 1.0), threshold=(0.05, 4.0)))
    """Genes are clipped to these ranges when a genome is unpacked."""
    init: QuadraticRanges = field(default_factory=lambda: QuadraticRanges(
        gain=(0.0, 0.1), threshold=(0.2, 2.0)))
    """New genomes draw their genes uniformly from these ranges."""


class QuadraticNeuron(NeuronModel):
    """v = v + gain * v^2 + I, clipped to [-10, 10]; spike and v = 0 at the threshold."""

    name = 'quadratic'
    settings = QuadraticConfig
    param_names = ('gain', 'threshold')
    state_names = ('v',)

    def initial_state(self, shape, dtype=np.float64):
        return {'v': np.zeros(shape, dtype)}

    def step(self, state, current, params):
        v = np.clip(state['v'] + params['gain'] * state['v'] ** 2 + current, -10.0, 10.0)
        spikes = v >= params['threshold']
        return {'v': np.where(spikes, 0.0, v)}, spikes
'''


def _add_line_after(path: Path, anchor: str, line: str) -> None:
    text = path.read_text()
    assert anchor in text, anchor
    path.write_text(text.replace(anchor, anchor + line, 1))


@pytest.fixture(scope='module')
def extended(tmp_path_factory) -> Path:
    """A copy of the packages and config/ with the world, optimizer and neuron added."""
    root = tmp_path_factory.mktemp('extended')
    for name in ('lowg_rover_sim', 'lowg_snn_controller', 'lowg_evolution', 'config', 'urdf'):
        # copy2 keeps the files' times: numba's on-disk cache of the kernels stays valid
        shutil.copytree(REPO / name, root / name, copy_function=shutil.copy2)
    _add_line_after(root / 'config' / 'worlds.yaml', '\nworlds:\n',
                    '  titan: {gravity_mps2: 1.35}\n')
    (root / 'lowg_evolution' / 'optimizers' / 'hill.py').write_text(HILL)
    _add_line_after(root / 'lowg_evolution' / 'optimizers' / '__init__.py',
                    '    (CMAES, CMAESHyper),\n', '    (Hill, HillHyper),\n')
    _add_line_after(root / 'lowg_evolution' / 'optimizers' / '__init__.py',
                    'from .ga import GA, GAHyper\n', 'from .hill import Hill, HillHyper\n')
    (root / 'lowg_snn_controller' / 'quadratic_neuron.py').write_text(QUADRATIC)
    _add_line_after(root / 'lowg_snn_controller' / 'neuron_registry.py',
                    "    'lif': 'lowg_snn_controller.neurons:LeakyIntegrateFireNeuron',\n",
                    "    'quadratic': 'lowg_snn_controller.quadratic_neuron:QuadraticNeuron',\n")
    return root


def _evolve_in(root: Path, runs: dict[str, list[str]]) -> dict[str, dict]:
    """``lowg-evolve`` of the copy ``root`` for each run (out directory -> flags), in one
    interpreter (imported once); each run's final.json."""
    env = {**os.environ, 'PYTHONPATH': str(root),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    env.pop(WORLDS_ENV, None)
    code = textwrap.dedent("""
        import json, sys
        from lowg_evolution.evolve_cli import main
        for out, flags in json.loads(sys.argv[1]).items():
            if main(flags + ['--out', out]) != 0:
                sys.exit(f'{out}: lowg-evolve failed')
    """)
    done = subprocess.run(
        [sys.executable, '-c', code, json.dumps({out: TINY + flags
                                                 for out, flags in runs.items()})],
        cwd=root, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.count('2 generations') == len(runs), done.stdout
    return {out: json.loads((Path(out) / 'final.json').read_text()) for out in runs}


def test_a_world_an_optimizer_and_a_neuron_model_each_added_in_one_place(extended,
                                                                         tmp_path):
    world, hill, neuron = (str(tmp_path / name) for name in ('titan', 'hill', 'quadratic'))
    final = _evolve_in(extended, {
        world: ['--task', 'titan', '--algo', 'ga'],
        hill: ['--algo', 'hill', '--hyper', 'sigma=0.1'],
        neuron: ['--algo', 'ga', '--controller', 'snn.neuron_model=quadratic']})
    assert final[world]['task'] == 'titan'
    assert final[hill]['algo'] == 'hill'
    assert final[neuron]['arch'] == 'snn'
    assert 'neuron_model: quadratic' in (Path(neuron) / 'config.yaml').read_text()


def test_a_world_through_the_worlds_file_that_lowg_worlds_names(tmp_path, monkeypatch,
                                                                 capsys):
    worlds = tmp_path / 'worlds.yaml'
    worlds.write_text((REPO / 'config' / 'worlds.yaml').read_text().replace(
        '\nworlds:\n', '\nworlds:\n  titan: {gravity_mps2: 1.35}\n', 1))
    with pytest.raises(SystemExit):  # not a world of config/worlds.yaml
        main(['--task', 'titan', *TINY, '--out', str(tmp_path / 'x')])
    assert "invalid choice: 'titan'" in capsys.readouterr().err
    monkeypatch.setenv(WORLDS_ENV, str(worlds))
    assert main(['--task', 'titan', '--algo', 'ga', *TINY,
                 '--out', str(tmp_path / 'run')]) == 0
    final = json.loads((tmp_path / 'run' / 'final.json').read_text())
    assert final['task'] == 'titan'
