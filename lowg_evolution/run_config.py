"""The configuration of an evolution run, validated once (``config/evolve_*.yaml``)."""
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from lowg_rover_sim.config import ConfigError, read_yaml
from lowg_rover_sim.tasks import TASKS

ARCHS = ('snn', 'rnn', 'mlp')
ALGOS = ('ga', 'nes', 'de', 'cmaes')


@dataclass(frozen=True)
class RunConfig:
    """One evolution run (thesis 4.4, 4.5). Defaults are the thesis protocol."""

    task: str = 'moon'
    arch: str = 'snn'
    algo: str = 'de'
    generations: int = 500
    population: int = 100
    episodes: int = 15            # episodes averaged into a new individual's fitness
    epoch: int = 100              # generations between whole-population re-tests
    retest_episodes: int = 30     # episodes of an epoch re-test (and of the NES centre)
    final_episodes: int = 100     # episodes of the best individual's final test
    early_stop: bool = True       # stop when an epoch does not raise the re-tested best
    seed: int = 0
    threads: int | None = None    # physics threads (None: all cores)
    steps: int | None = None      # episode length cap (None: the task's, 1000)
    reset_noise_scale: float | None = None
    hyper: dict = field(default_factory=dict)       # optimizer hyperparameters
    controller: dict = field(default_factory=dict)  # controllers.yaml overrides

    def validate(self) -> 'RunConfig':
        if self.task not in TASKS:
            raise ConfigError(f'unknown task {self.task!r}; valid tasks: {", ".join(TASKS)}')
        if self.arch not in ARCHS:
            raise ConfigError(f'unknown arch {self.arch!r}; expected one of {", ".join(ARCHS)}')
        if self.algo not in ALGOS:
            raise ConfigError(f'unknown algo {self.algo!r}; expected one of {", ".join(ALGOS)}')
        for name in ('generations', 'population', 'episodes', 'epoch', 'retest_episodes',
                     'final_episodes'):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f'{name} must be an integer >= 1, got {value!r}')
        if self.population < 2:
            raise ConfigError(f'population must be >= 2, got {self.population}')
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f'seed must be an integer >= 0, got {self.seed!r}')
        if self.threads is not None and (not isinstance(self.threads, int) or self.threads < 1):
            raise ConfigError(f'threads must be an integer >= 1, got {self.threads!r}')
        if self.steps is not None and (not isinstance(self.steps, int) or self.steps < 1):
            raise ConfigError(f'steps must be an integer >= 1, got {self.steps!r}')
        if not isinstance(self.hyper, dict) or not isinstance(self.controller, dict):
            raise ConfigError('hyper and controller must be mappings')
        return self

    def to_dict(self) -> dict:
        return asdict(self)

    def identity(self) -> dict:
        """What must match for ``--resume`` (threads do not change results)."""
        d = self.to_dict()
        d.pop('threads')
        d.pop('generations')
        return d


def load_run_config(path: Path | str | None, **overrides) -> RunConfig:
    """A RunConfig from a YAML preset (or the defaults), then command-line overrides."""
    values = {}
    if path is not None:
        data = read_yaml(path)
        if not isinstance(data, dict):
            raise ConfigError(f'{path}: expected a mapping of run settings')
        values.update(data)
    values.update({k: v for k, v in overrides.items() if v is not None})
    known = {f.name for f in fields(RunConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f'unknown run setting(s) {", ".join(unknown)}; '
                          f'expected some of {", ".join(sorted(known))}')
    if values.get('hyper') is None:
        values['hyper'] = {}
    if values.get('controller') is None:
        values['controller'] = {}
    return RunConfig(**values).validate()
