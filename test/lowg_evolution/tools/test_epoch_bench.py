"""The epoch benchmark command still builds on the benchmark helpers it imports."""
import pytest

from lowg_evolution.tools import epoch_bench


def test_epoch_bench_imports_and_shows_its_help(capsys):
    with pytest.raises(SystemExit) as stop:
        epoch_bench.main(['--help'])
    assert stop.value.code == 0
    assert '--generations' in capsys.readouterr().out
