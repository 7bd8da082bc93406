"""The tiny test-only study of the lowg-study tests: two architectures, two seeds, seconds
per run."""

TINY = {
    'study': 'tiny',
    'title': 'a test study',
    'tasks': ['moon'],
    'archs': ['snn', 'mlp'],
    'algos': ['de'],
    'seeds': [0, 1],
    'protocol': {'generations': 4, 'population': 6, 'episodes': 1, 'epoch': 2,
                 'retest_episodes': 1, 'final_episodes': 8, 'early_stop': False, 'steps': 60},
    'hyper': {'de': {'couples': 1}},
    'presets': {'thesis': {}, 'quick': {}, 'smoke': {}},
    'tables': [
        {'name': 'Table 8', 'title': 'the Moon', 'rows': 'algo', 'columns': 'arch',
         'statistic': 'median', 'thesis': {'de': {'mlp': -186.7, 'snn': 578.8}}},
        {'name': 'Table 9', 'title': 'SNN', 'where': {'arch': 'snn'}, 'rows': 'algo',
         'statistics': ['mean', 'median', 'std'],
         'thesis': {'de': {'mean': 575.6, 'median': 578.8, 'std': 20.8}}}],
    'comparisons': [{'label': 'the Moon', 'by': 'arch', 'order': ['snn', 'mlp'],
                     'per': 'algo'}],
}
