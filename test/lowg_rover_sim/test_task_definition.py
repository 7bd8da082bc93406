"""Fitness regimes and task definitions: the task a run is evolved on, beyond its name."""
import pytest

from lowg_rover_sim.config import ConfigError, load_fitness_regimes, load_worlds
from lowg_rover_sim.task_definition import describe, resolve, TaskDefinition
from lowg_rover_sim.tasks import make_task


def test_the_shipped_regimes_are_default_thesis_and_walk():
    regimes = load_fitness_regimes()
    assert list(regimes) == ['default', 'thesis', 'walk']
    assert not regimes['default'].reward and not regimes['default'].rover
    assert regimes['thesis'].reward['survival_reward'] == 0.2
    assert regimes['thesis'].reward['fall_cost'] == 150.0
    assert regimes['thesis'].rover['leg_stiffness_nm_per_rad'] == 0.0
    assert set(regimes['thesis'].worlds) == {'mars', 'moon', 'ceres'}
    assert regimes['walk'].reward['survival_reward'] == 0.0 and not regimes['walk'].worlds


def test_a_regime_and_overrides_layer_over_the_defaults():
    world, sim = resolve(TaskDefinition('moon', 'thesis', {'forward_weight': 3.0},
                                        {'leg_stiffness_nm_per_rad': 20.0}))
    assert world.reward.energy_weight_earth == 1.0  # the regime's
    assert world.reward.survival_reward == 0.2      # the regime's
    assert world.reward.forward_weight == 3.0       # the override's
    assert sim.leg_stiffness_nm_per_rad == 20.0     # the override's, over the Moon's own
    assert sim.leg_damping_nms_per_rad == 40.0      # the regime's
    assert world.gravity_mps2 == load_worlds()['moon'].gravity_mps2
    task = make_task(TaskDefinition('moon', 'thesis'))
    assert task.world.reward.fall_cost == 150.0
    assert task.sim.leg_stiffness_nm_per_rad == 13.0  # the Moon's own


def test_a_regime_has_constants_per_world_and_a_variant_takes_its_worlds():
    def resolved(task):
        world, sim = resolve(TaskDefinition(task, 'thesis'))
        return (world.reward.energy_weight_earth, world.reward.survival_reward,
                sim.leg_stiffness_nm_per_rad, sim.leg_damping_nms_per_rad)

    assert resolved('mars') == (1.0, 0.2, 32.0, 40.0)
    assert resolved('moon') == (1.0, 0.2, 13.0, 40.0)
    assert resolved('ceres') == (10.0, 0.45, 1.0, 10.0)
    assert resolved('earth') == (1.0, 0.2, 0.0, 40.0)  # no constants of its own
    assert resolved('ceres_low_movement_cost') == resolved('ceres')
    world, _ = resolve(TaskDefinition('ceres_low_movement_cost', 'thesis'))
    assert world.energy_weight_scale == 0.1  # the variant's own factor still applies
    assert describe(TaskDefinition('mars', 'thesis'))['resolved_rover'][
        'leg_stiffness_nm_per_rad'] == 32.0


def test_the_default_definition_builds_the_task_its_name_builds():
    by_name, by_definition = make_task('moon'), make_task(TaskDefinition('moon'))
    assert by_name.world == by_definition.world
    record = describe(TaskDefinition('moon'))
    assert record['resolved_reward']['survival_reward'] == 1.0
    assert record['resolved_rover']['leg_stiffness_nm_per_rad'] == 150.0
    assert record['episode_steps'] == 1000


@pytest.mark.parametrize('definition, message', [
    (TaskDefinition('moon', 'lazy'), 'fitness: expected one of default, thesis, walk, got str'),
    (TaskDefinition('moon', reward={'speed': 1.0}), "unknown key 'reward.speed'"),
    (TaskDefinition('moon', rover={'friction': -1.0}), 'friction'),
    (TaskDefinition('ant', 'thesis'), "task 'ant' keeps Gymnasium's reward"),
])
def test_a_bad_definition_is_one_line(definition, message):
    with pytest.raises(ConfigError) as error:
        make_task(definition)
    assert message in str(error.value)
    assert '\n' not in str(error.value)


def test_a_fall_costs_once_at_the_step_it_happens():
    import numpy as np

    from lowg_rover_sim.vec_env import make_vec

    no_springs = {'leg_stiffness_nm_per_rad': 0.0, 'leg_damping_nms_per_rad': 5.0}
    env = make_vec(TaskDefinition('moon', 'thesis', rover=no_springs), 1, num_threads=1,
                   autoreset=False)
    try:
        env.reset(seed=0)
        survive = []
        for _ in range(200):  # every effort 0 and no stiffness: the rover folds and falls
            _, _, terminated, _, info = env.step(np.zeros((1, 13)))
            survive.append(float(info['reward_survive'][0]))
            if terminated[0]:
                break
        assert terminated[0]
        assert survive[-1] == -150.0 and set(survive[:-1]) == {0.2}
    finally:
        env.close()
