"""What a command prints for an error: a user's mistake (UserError and the error types that
derive from it, a missing file) is one line and exit status 2; any other exception, a plain
ValueError included, is a bug and keeps its traceback."""
import pytest

from lowg_evolution.evolution import RunDirError
from lowg_evolution.optimizers import OptimizerConfigError
from lowg_evolution.study.records import StudyError
from lowg_rover_sim.base.cli import cli_errors, UserError
from lowg_rover_sim.base.typed_config import ConfigError
from lowg_rover_sim.tasks import UnknownTaskError
from lowg_snn_controller.genome_file import GenomeFileError


def _raising(error):
    @cli_errors
    def main():
        raise error
    return main


@pytest.mark.parametrize('error', [
    UserError('--steps must be >= 1, got 0'), ConfigError('f.yaml: count: expected int'),
    RunDirError('runs/x exists'), GenomeFileError('g.npz: not an npz'),
    StudyError('s.yaml: no runs'), OptimizerConfigError('de: F must be > 0'),
    UnknownTaskError("unknown task 'venus'"), FileNotFoundError('g.npz: no such file'),
], ids=lambda e: type(e).__name__)
def test_a_user_error_is_one_line_and_exit_2(error, capsys):
    assert _raising(error)() == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.endswith(f': error: {error}\n'), err


@pytest.mark.parametrize('error', [ValueError('operands could not be broadcast'),
                                   KeyError('genome'), TypeError('NoneType')],
                         ids=lambda e: type(e).__name__)
def test_any_other_exception_keeps_its_traceback(error):
    with pytest.raises(type(error)):
        _raising(error)()


def test_the_user_error_types_are_value_errors_for_callers_that_catch_those():
    for cls in (UserError, ConfigError, RunDirError, GenomeFileError, StudyError,
                OptimizerConfigError, UnknownTaskError):
        assert issubclass(cls, UserError) and issubclass(cls, ValueError), cls
