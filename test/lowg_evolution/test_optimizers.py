"""Tests of lowg_evolution.optimizers (thesis 3.1 Algorithms 1-3, 4.3 defaults, 4.4)."""
import json

import numpy as np
import pytest

from lowg_evolution.optimizers import (
    from_state_dict,
    make,
    OptimizerConfigError,
    OPTIMIZERS,
)
from lowg_evolution.optimizers.ga import fitness_weights, rank_weights
from lowg_evolution.optimizers.nes import centered_ranks, raw_fitness

DIM = 10
NAMES = ('ga', 'nes', 'de', 'cmaes')


def sphere(x):
    """Maximised: -||x - 3||^2, optimum 0 at x = 3."""
    x = np.atleast_2d(x)
    return -np.sum((x - 3.0) ** 2, axis=1)


def step(opt, fitness_fn=sphere, centre=True):
    """One generation: ask, evaluate the unknown ones, tell; NES/CMA-ES centre evaluated."""
    x = opt.ask()
    known = opt.known_fitness
    f = np.where(np.isnan(known), fitness_fn(x), np.nan)
    opt.tell(f)
    if centre and opt.name in ('nes', 'cmaes'):
        genomes, _ = opt.current()
        opt.set_current_fitness(fitness_fn(genomes))
    return x


def test_registry():
    assert OPTIMIZERS == NAMES
    assert issubclass(OptimizerConfigError, ValueError)


# ---- improvement -----------------------------------------------------------------------------

@pytest.mark.parametrize('name, hyper, gens, target', [
    ('ga', {}, 250, -0.5),
    ('nes', {'sigma': 0.1, 'learning_rate': 1.0}, 150, -0.01),
    ('de', {'F': 0.5}, 250, -0.5),
    ('cmaes', {'sigma0': 0.5}, 150, -1e-6),
])
def test_improves_sphere(name, hyper, gens, target):
    opt = make(name, DIM, 20, seed=3, **hyper)
    step(opt)
    start = opt.best[1]
    for _ in range(gens):
        step(opt)
    assert opt.generation == gens + 1
    assert opt.best[1] > target > start
    assert np.allclose(opt.best[0], 3.0, atol=0.5)


@pytest.mark.parametrize('name', NAMES)
def test_thesis_defaults_improve(name):
    opt = make(name, DIM, 20, seed=4)
    step(opt)
    start = opt.best[1]
    for _ in range(40):
        step(opt)
    assert opt.best[1] > start


def test_defaults_are_thesis_choices():
    assert make('ga', 2, 4, seed=0).hyper.__dict__ == {
        'sigma': 0.05, 'elites': 1, 'selection': 'fitness', 'selection_smoothing': 0.1}
    assert make('nes', 2, 4, seed=0).hyper.__dict__ == {
        'sigma': 0.05, 'learning_rate': 0.01, 'fitness_shaping': 'none'}
    assert make('de', 2, 11, seed=0).hyper.__dict__ == {
        'F': 0.1, 'Cr': 0.9, 'couples': 5, 'base': 'best'}
    assert make('cmaes', 2, 4, seed=0).hyper.__dict__ == {'sigma0': 0.05, 'diagonal': None}


def test_cmaes_goes_diagonal_for_large_genomes():
    assert make('cmaes', 1001, 4, seed=0)._es.opts['CMA_diagonal'] is True
    assert make('cmaes', 50, 4, seed=0)._es.opts['CMA_diagonal'] is False


# ---- protocol --------------------------------------------------------------------------------

@pytest.mark.parametrize('name', NAMES)
def test_ask_shape_and_protocol_errors(name):
    opt = make(name, DIM, 12, seed=0)
    with pytest.raises(RuntimeError, match='before ask'):
        opt.tell(np.zeros(12))
    with pytest.raises(RuntimeError):
        _ = opt.known_fitness
    with pytest.raises(RuntimeError):
        _ = opt.best
    x = opt.ask()
    assert x.shape == (12, DIM) and x.dtype == np.float64
    assert np.array_equal(opt.ask(), x)  # asking again draws nothing new
    assert opt.known_fitness.shape == (12,)
    with pytest.raises(ValueError, match=r'\(12,\).*\(11,\)'):
        opt.tell(np.zeros(11))
    with pytest.raises(ValueError, match=r'\(12,\).*\(12, 1\)'):
        opt.tell(np.zeros((12, 1)))
    with pytest.raises(ValueError, match=r'\+inf'):
        opt.tell(np.full(12, np.inf))
    opt.tell(sphere(x))
    assert opt.generation == 1
    genomes, fitness = opt.current()
    assert genomes.shape[1] == DIM and fitness.shape == (genomes.shape[0],)
    with pytest.raises(ValueError, match='shape'):
        opt.set_current_fitness(np.zeros(genomes.shape[0] + 1))
    x = opt.ask()
    assert x.shape == (12, DIM)


@pytest.mark.parametrize('name', NAMES)
def test_set_current_fitness_changes_best(name):
    opt = make(name, DIM, 12, seed=1)
    for _ in range(3):
        step(opt)
    genomes, fitness = opt.current()
    new = np.full(genomes.shape[0], -1e9)
    new[-1] = 1e9
    opt.set_current_fitness(new)
    best_genome, best_fitness = opt.best
    assert best_fitness == 1e9
    assert np.array_equal(best_genome, genomes[-1])
    assert np.array_equal(opt.current()[1], new)


def test_initial_population_used():
    init = np.arange(4 * 3, dtype=float).reshape(4, 3)
    for name, hyper in (('ga', {}), ('nes', {}), ('de', {'couples': 1})):
        opt = make(name, 3, 4, seed=0, initial_population=init, **hyper)
        assert np.array_equal(opt.ask(), init)
    cm = make('cmaes', 3, 4, seed=0, initial_population=init)
    assert np.array_equal(cm.current()[0][0], init.mean(axis=0))
    assert np.array_equal(make('cmaes', 3, 4, seed=0).current()[0][0], np.zeros(3))


# ---- NaN handling ------------------------------------------------------------------------------

def nan_half(x):
    f = sphere(x)
    f[::2] = np.nan
    f[1::4] = -np.inf
    return f


@pytest.mark.parametrize('name', NAMES)
def test_nan_ranks_last(name):
    opt = make(name, DIM, 16, seed=2)
    for _ in range(30):
        x = step(opt, nan_half)
        assert np.all(np.isfinite(x))
        assert np.all(np.isfinite(opt.current()[0]))
        genome, fitness = opt.best
        assert np.isfinite(fitness)
    # all NaN: still no NaN genomes, the algorithm keeps running
    for _ in range(3):
        x = step(opt, lambda x: np.full(x.shape[0], np.nan))
        assert np.all(np.isfinite(x))


def test_ga_with_nans_still_improves():
    opt = make('ga', DIM, 20, seed=5)
    step(opt, nan_half)
    start = opt.best[1]
    for _ in range(100):
        step(opt, nan_half)
    assert opt.best[1] > start + 10


def test_ga_nan_individual_is_never_elite_or_best():
    init = np.zeros((6, 2))
    init[:, 0] = np.arange(6)
    opt = make('ga', 2, 6, seed=0, elites=2, initial_population=init)
    opt.ask()
    opt.tell(np.array([np.nan, 1.0, np.nan, 5.0, -np.inf, 2.0]))
    assert opt.best == (pytest.approx(init[3]), 5.0)
    opt.ask()
    assert np.array_equal(opt.known_fitness[:2], [5.0, 2.0])


def test_de_nan_trial_never_replaces_finite_parent():
    opt = make('de', DIM, 12, seed=3, couples=2)
    step(opt)
    parents, parent_f = opt.current()
    opt.ask()
    opt.tell(np.full(12, np.nan))
    genomes, fitness = opt.current()
    assert np.array_equal(genomes, parents) and np.array_equal(fitness, parent_f)


def test_de_finite_trial_replaces_nan_parent():
    opt = make('de', DIM, 12, seed=3, couples=2)
    x0 = opt.ask()
    opt.tell(np.where(np.arange(12) < 6, np.nan, sphere(x0)))
    trials = opt.ask()
    opt.tell(np.full(12, -1e12))
    genomes, fitness = opt.current()
    assert np.array_equal(genomes[:6], trials[:6]) and np.all(fitness[:6] == -1e12)
    assert np.array_equal(genomes[6:], x0[6:])


# ---- GA ----------------------------------------------------------------------------------------

def test_ga_elite_carried_unchanged_with_known_fitness():
    opt = make('ga', DIM, 10, seed=7, elites=3)
    x = opt.ask()
    assert np.all(np.isnan(opt.known_fitness))
    f = sphere(x)
    opt.tell(f)
    order = np.argsort(-f)[:3]
    new = opt.ask()
    known = opt.known_fitness
    assert np.array_equal(new[:3], x[order])
    assert np.array_equal(known[:3], f[order])
    assert np.all(np.isnan(known[3:]))
    told = sphere(new)
    told[:3] = -1e9  # ignored: the elites' fitness is known
    opt.tell(told)
    assert np.array_equal(opt.current()[1][:3], f[order])
    assert opt.best[1] == max(f.max(), told[3:].max())


def test_ga_set_current_fitness_updates_pending_elite():
    opt = make('ga', 3, 5, seed=0)
    step(opt)
    opt.ask()
    elite_before = opt.known_fitness[0]
    f = opt.current()[1] - 1.0
    opt.set_current_fitness(f)
    assert opt.known_fitness[0] == elite_before - 1.0


def test_rank_weights():
    w = rank_weights(np.array([10.0, np.nan, 30.0, 20.0]))
    assert np.allclose(w, np.array([2, 1, 4, 3]) / 10)


@pytest.mark.parametrize('selection, share', [('rank', 0.75), ('uniform', 0.5)])
def test_ga_parent_selection_statistics(selection, share):
    n = 2000
    init = np.arange(n, dtype=float)[:, None]
    opt = make('ga', 1, n, seed=11, elites=0, sigma=1e-6, selection=selection,
               initial_population=init)
    opt.ask()
    opt.tell(np.arange(n, dtype=float))  # individual i has rank i + 1
    parents = np.rint(opt.ask()[:, 0]).astype(int)
    top_half = np.mean(parents >= n // 2)
    assert abs(top_half - share) < 0.03
    if selection == 'rank':  # the sampled parents follow w_i proportional to i + 1
        assert np.mean(parents) == pytest.approx((2 * n + 1) / 3, rel=0.03)


# ---- DE ----------------------------------------------------------------------------------------

@pytest.mark.parametrize('cr', [0.9, 0.1])
def test_de_crossover_share(cr):
    dim, n = 200, 20
    opt = make('de', dim, n, seed=5, Cr=cr, couples=2)
    step(opt)
    pop = opt.current()[0]
    trials = opt.ask()
    from_mutant = trials != pop
    assert np.all(from_mutant.sum(axis=1) >= 1)  # j_rand
    expected = cr + (1 - cr) / dim
    assert from_mutant.mean() == pytest.approx(expected, abs=0.02)


def test_de_crossover_zero_takes_one_gene():
    opt = make('de', 30, 8, seed=5, Cr=0.0, couples=1)
    step(opt)
    pop = opt.current()[0]
    assert np.all((opt.ask() != pop).sum(axis=1) == 1)


def test_de_base_best_vs_random():
    spread = {}
    for base in ('best', 'random'):
        opt = make('de', DIM, 20, seed=6, F=1e-8, Cr=1.0, couples=1, base=base)
        step(opt)
        best = opt.best[0]
        trials = opt.ask()
        spread[base] = np.abs(trials - best).max()
        if base == 'random':  # each trial sits on a population member other than the target
            pop = opt.current()[0]
            d = np.abs(trials[:, None, :] - pop[None, :, :]).max(axis=2)
            nearest = d.argmin(axis=1)
            assert np.all(d.min(axis=1) < 1e-6)
            assert np.all(nearest != np.arange(20))
    assert spread['best'] < 1e-6 < 1.0 < spread['random']


def test_de_tournament_ties_keep_parent():
    opt = make('de', 4, 6, seed=0, couples=2)
    x0 = opt.ask()
    opt.tell(np.arange(6, dtype=float))
    trials = opt.ask()
    opt.tell(np.array([0.0, 1.0, 2.0, 4.0, 3.0, 6.0]))  # ties, better, worse, better
    genomes, fitness = opt.current()
    assert np.array_equal(genomes[:3], x0[:3])
    assert np.array_equal(genomes[3], trials[3]) and np.array_equal(genomes[4], x0[4])
    assert np.array_equal(genomes[5], trials[5])
    assert np.array_equal(fitness, [0.0, 1.0, 2.0, 4.0, 4.0, 6.0])


# ---- NES ---------------------------------------------------------------------------------------

def test_nes_first_centre_is_best_of_initial_population():
    opt = make('nes', DIM, 10, seed=8)
    x = opt.ask()
    f = sphere(x)
    opt.tell(f)
    centre, centre_f = opt.current()
    assert np.array_equal(centre[0], x[np.argmax(f)]) and centre_f[0] == f.max()
    assert opt.best[1] == f.max()


def test_nes_antithetic_pairs_and_update():
    sigma, lr, n = 0.05, 0.01, 10
    opt = make('nes', DIM, n, seed=9, sigma=sigma, learning_rate=lr)
    step(opt)
    centre = opt.current()[0][0]
    x = opt.ask()
    eps = x - centre
    assert np.allclose(eps[: n // 2], -eps[n // 2:], atol=1e-12)
    assert np.std(eps) == pytest.approx(sigma, rel=0.2)
    f = sphere(x)
    opt.tell(f)
    new_centre, new_f = opt.current()
    expected = centre + lr / (n * sigma) * (eps.T @ f)  # Algorithm 2
    assert np.allclose(new_centre[0], expected, atol=1e-12)
    assert np.isnan(new_f[0])
    assert opt.best[1] == f.max()  # centre unknown: best of the samples
    opt.set_current_fitness([f.max() + 1])
    assert np.array_equal(opt.best[0], new_centre[0])


def test_nes_raw_fitness_replaces_nan_by_worst_finite():
    assert np.array_equal(raw_fitness(np.array([1.0, np.nan, -2.0, -np.inf])),
                          [1.0, -2.0, -2.0, -2.0])
    assert np.array_equal(raw_fitness(np.array([np.nan, np.nan])), [0.0, 0.0])


def test_nes_population_must_be_even():
    with pytest.raises(OptimizerConfigError, match='even'):
        make('nes', DIM, 11, seed=0)


def test_nes_centered_ranks():
    assert np.allclose(centered_ranks(np.array([3.0, np.nan, 1.0])), [0.5, -0.5, 0.0])
    opt = make('nes', DIM, 20, seed=3, sigma=0.1, learning_rate=1.0,
               fitness_shaping='centered_ranks')
    step(opt)
    start = opt.best[1]
    for _ in range(100):
        step(opt, nan_half)
    assert opt.best[1] > start


# ---- CMA-ES ------------------------------------------------------------------------------------

def test_cmaes_leaves_global_numpy_random_alone(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    opt = make('cmaes', DIM, 8, seed=1)
    for _ in range(5):
        step(opt)
    assert np.array_equal(np.random.get_state()[1], before)
    assert list(tmp_path.iterdir()) == []  # no outcmaes files
    assert capsys.readouterr() == ('', '')  # quiet


def test_cmaes_replay_mismatch_detected():
    opt = make('cmaes', DIM, 8, seed=1)
    for _ in range(4):
        step(opt)
    d = opt.state_dict()
    d['fitness_history'] = d['fitness_history'][:, ::-1].copy()
    with pytest.raises(ValueError, match='replay'):
        make('cmaes', DIM, 8, seed=1).load_state_dict(d)


# ---- determinism and resume --------------------------------------------------------------------

def run_asks(name, seed, gens=6):
    opt = make(name, DIM, 12, seed=seed)
    return [step(opt) for _ in range(gens)], opt.best


@pytest.mark.parametrize('name', NAMES)
def test_determinism(name):
    a, best_a = run_asks(name, 1)
    b, best_b = run_asks(name, 1)
    c, _ = run_asks(name, 2)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert np.array_equal(best_a[0], best_b[0]) and best_a[1] == best_b[1]
    assert not np.array_equal(a[-1], c[-1])


def noisy(seed):
    """A noisy fitness with occasional NaN, deterministic per call sequence."""
    rng = np.random.default_rng(seed)

    def f(x):
        v = sphere(x) + rng.normal(0, 0.1, x.shape[0])
        v[rng.random(x.shape[0]) < 0.1] = np.nan
        return v
    return f


def drive(opt, fitness_fn, gens, record, retest_every=3):
    for _ in range(gens):
        x = step(opt, fitness_fn)
        if opt.generation % retest_every == 0:
            genomes, _ = opt.current()
            opt.set_current_fitness(fitness_fn(genomes))
        record.append((x, opt.best, opt.current()))


def same(rec_a, rec_b):
    assert len(rec_a) == len(rec_b)
    for (xa, ba, ca), (xb, bb, cb) in zip(rec_a, rec_b):
        assert np.array_equal(xa, xb)
        assert np.array_equal(ba[0], bb[0])
        assert np.array_equal(ba[1], bb[1], equal_nan=True)
        assert np.array_equal(ca[0], cb[0])
        assert np.array_equal(ca[1], cb[1], equal_nan=True)


def save_and_load(state, path):
    np.savez(path, **state)
    with np.load(path, allow_pickle=False) as data:
        loaded = {k: data[k] for k in data.files}
    assert all(v.dtype != object for v in loaded.values())
    json.loads(str(loaded['rng_state']))
    return loaded


@pytest.mark.parametrize('seed', [5, None])
@pytest.mark.parametrize('name', NAMES)
def test_state_dict_round_trip_is_bit_identical(name, seed, tmp_path):
    hyper = {'de': {'couples': 2}}.get(name, {})
    full = make(name, DIM, 12, seed=seed, **hyper)
    resumed = from_state_dict(save_and_load(full.state_dict(), tmp_path / 's0.npz'))
    rec_full, rec_res = [], []
    fn_full, fn_res = noisy(1), noisy(1)
    drive(full, fn_full, 9, rec_full)

    drive(resumed, fn_res, 3, rec_res)
    # stopped after tell, loaded into an optimizer built with another seed
    loaded = save_and_load(resumed.state_dict(), tmp_path / 's1.npz')
    resumed = make(name, DIM, 12, seed=1234, **hyper)
    resumed.load_state_dict(loaded)
    drive(resumed, fn_res, 3, rec_res)
    # stopped between ask and tell
    x = resumed.ask()
    resumed = from_state_dict(save_and_load(resumed.state_dict(), tmp_path / 's2.npz'))
    assert np.array_equal(resumed.ask(), x)
    drive(resumed, fn_res, 3, rec_res)
    same(rec_full, rec_res)


def test_load_state_dict_refuses_other_settings():
    d = make('ga', DIM, 12, seed=0).state_dict()
    with pytest.raises(ValueError, match='hyper'):
        make('ga', DIM, 12, seed=0, sigma=0.1).load_state_dict(d)
    with pytest.raises(ValueError, match='name'):
        make('de', DIM, 12, seed=0, couples=2).load_state_dict(d)
    with pytest.raises(ValueError, match='population'):
        make('ga', DIM, 13, seed=0).load_state_dict(d)


# ---- invalid settings --------------------------------------------------------------------------

BAD = [
    (('pso', 3, 10), {}, 'unknown optimizer.*ga, nes, de, cmaes'),
    (('ga', 0, 10), {}, 'dim'),
    (('ga', 2.5, 10), {}, 'dim'),
    (('ga', 3, 1), {}, 'population'),
    (('ga', 3, True), {}, 'population'),
    (('ga', 3, 10), {'seed': -1}, 'seed'),
    (('ga', 3, 10), {'seed': 1.5}, 'seed'),
    (('ga', 3, 10), {'sigma': 0}, 'sigma'),
    (('ga', 3, 10), {'sigma': -0.1}, 'sigma'),
    (('ga', 3, 10), {'sigma': float('nan')}, 'sigma'),
    (('ga', 3, 10), {'sigma': float('inf')}, 'sigma'),
    (('ga', 3, 10), {'sigma': '0.1'}, 'sigma'),
    (('ga', 3, 10), {'elites': -1}, 'elites'),
    (('ga', 3, 10), {'elites': 10}, 'elites'),
    (('ga', 3, 10), {'elites': 1.0}, 'elites'),
    (('ga', 3, 10), {'selection': 'ledger'}, 'selection'),
    (('ga', 3, 10), {'selection': 1}, 'selection'),
    (('ga', 3, 10), {'parent_selection': 'rank'}, 'unknown hyperparameter.*parent_selection'),
    (('ga', 3, 10), {'selection_smoothing': 1.5}, 'selection_smoothing'),
    (('ga', 3, 10), {'selection_smoothing': float('nan')}, 'selection_smoothing'),
    (('ga', 3, 10), {'learning_rate': 0.1}, 'unknown hyperparameter.*learning_rate'),
    (('nes', 3, 10), {'learning_rate': 0}, 'learning_rate'),
    (('nes', 3, 10), {'learning_rate': -1}, 'learning_rate'),
    (('nes', 3, 10), {'sigma': 0}, 'sigma'),
    (('nes', 3, 9), {}, 'even'),
    (('nes', 3, 10), {'fitness_shaping': 'rank'}, 'fitness_shaping'),
    (('nes', 3, 10), {'elites': 1, 'foo': 2}, 'elites, foo'),
    (('de', 3, 10), {}, 'population must be >= 11'),
    (('de', 3, 11), {'base': 'random'}, 'population must be >= 12'),
    (('de', 3, 10), {'couples': 0}, 'couples'),
    (('de', 3, 10), {'couples': 2, 'Cr': 1.5}, 'Cr'),
    (('de', 3, 10), {'couples': 2, 'Cr': -0.1}, 'Cr'),
    (('de', 3, 10), {'couples': 2, 'F': 0}, 'F'),
    (('de', 3, 10), {'couples': 2, 'F': -1}, 'F'),
    (('de', 3, 10), {'couples': 2, 'base': 'worst'}, 'base'),
    (('cmaes', 3, 10), {'sigma0': 0}, 'sigma0'),
    (('cmaes', 3, 10), {'sigma0': float('nan')}, 'sigma0'),
    (('cmaes', 3, 10), {'diagonal': 'yes'}, 'diagonal'),
    (('cmaes', 3, 10), {'sigma': 0.1}, 'unknown hyperparameter.*sigma.*sigma0'),
    (('ga', 3, 10), {'initial_population': np.zeros((10, 4))}, r'\(10, 3\).*\(10, 4\)'),
    (('cmaes', 3, 10), {'initial_population': np.zeros((3, 10))}, 'initial_population'),
    (('ga', 3, 10), {'initial_population': np.full((10, 3), np.nan)}, 'finite'),
    (('de', 3, 11), {'initial_population': [['a'] * 3] * 11}, 'initial_population'),
]


@pytest.mark.parametrize('args, kwargs, message', BAD)
def test_invalid_settings_are_refused(args, kwargs, message):
    kwargs = {'seed': 0, **kwargs}
    with pytest.raises(OptimizerConfigError, match=message) as info:
        make(*args, **kwargs)
    assert '\n' not in str(info.value)


def test_default_selection_follows_fitness_spread_rank_selection_only_order():
    """Same seed, same ranks, different spreads (thesis 3.1.1, Table 2): rank selection
    gives the same offspring, the default fitness-proportional selection does not."""
    init = np.arange(8, dtype=float).reshape(8, 1)
    close = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    spread = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 800.0])  # same ranks
    offspring = {}
    for selection in ('rank', None):
        for name, fitness in (('close', close), ('spread', spread)):
            hyper = {} if selection is None else {'selection': selection}
            opt = make('ga', 1, 8, seed=21, initial_population=init, **hyper)
            opt.ask()
            opt.tell(fitness)
            offspring[selection, name] = opt.ask()
    assert np.array_equal(offspring['rank', 'close'], offspring['rank', 'spread'])
    assert not np.array_equal(offspring[None, 'close'], offspring[None, 'spread'])
    assert make('ga', 1, 8, seed=0).hyper.selection == 'fitness'


def test_fitness_weights_shift_by_the_minimum_and_mix_with_uniform():
    f = np.array([-10.0, np.nan, 10.0, 0.0, -np.inf])
    w = fitness_weights(f, smoothing=0.2)
    shifted = np.array([0.0, 0.0, 20.0, 10.0, 0.0])
    assert np.allclose(w, 0.8 * shifted / 30.0 + 0.2 / 5)
    assert w.sum() == pytest.approx(1.0)
    assert np.allclose(fitness_weights(np.full(4, 3.0), 0.1), 0.25)       # no spread
    assert np.allclose(fitness_weights(np.full(3, np.nan), 0.0), 1 / 3)    # none finite
    huge = fitness_weights(np.array([-1e308, 1e308]), 0.0)                 # no overflow
    assert np.allclose(huge, [0.0, 1.0])


def test_ga_fitness_selection_statistics():
    n, s = 2000, 0.1
    init = np.arange(n, dtype=float)[:, None]
    opt = make('ga', 1, n, seed=11, elites=0, sigma=1e-6, selection_smoothing=s,
               initial_population=init)
    opt.ask()
    opt.tell(np.arange(n, dtype=float) - 500.0)  # negative fitness too
    parents = np.rint(opt.ask()[:, 0]).astype(int)
    # w_i = (1 - s) i / sum(i) + s / n: mean parent (1 - s)(2n - 1)/3 + s (n - 1)/2
    expected = (1 - s) * (2 * n - 1) / 3 + s * (n - 1) / 2
    assert np.mean(parents) == pytest.approx(expected, rel=0.03)
