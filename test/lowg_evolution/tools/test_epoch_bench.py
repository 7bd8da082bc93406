"""The epoch benchmark: its command, and the public hooks through which it times a run."""
import pytest

from lowg_evolution.tools import epoch_bench


def test_epoch_bench_imports_and_shows_its_help(capsys):
    with pytest.raises(SystemExit) as stop:
        epoch_bench.main(['--help'])
    assert stop.value.code == 0
    assert '--generations' in capsys.readouterr().out


def test_the_timed_run_keeps_the_first_generation_and_its_physics_time(tmp_path):
    """epoch_bench times an ordinary run through its public hooks: the evaluator factory
    keeps the first generation's genomes and episode seeds, the envs count the physics."""
    from lowg_evolution.evaluation import episode_seeds
    from lowg_evolution.evolution import Evolution, PURPOSE_EVALUATION
    from lowg_evolution.run_config import load_run_config
    from lowg_evolution.tools.physics_timing import TimedMakeVec

    config = load_run_config(None, task='moon', arch='snn', algo='de', generations=1,
                             population=12, episodes=2, retest_episodes=2, final_episodes=2,
                             steps=10, threads=2, seed=3)
    timed = TimedMakeVec()
    evolution = Evolution(config, tmp_path / 'run', force=True,
                          evaluator_factory=epoch_bench.timed_evaluator_factory(timed))
    evolution.run(progress=False)
    genomes, seeds = evolution.evaluator.first
    assert genomes.shape == (12, evolution.policy.genome_size)
    assert seeds.tolist() == episode_seeds(3, 0, 2, PURPOSE_EVALUATION).tolist()
    assert timed.seconds > 0 and timed.env_steps > 0
    assert epoch_bench.same_episode_physics_limit(config, evolution.policy, genomes, seeds,
                                                  2) > 0
