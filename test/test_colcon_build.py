"""``colcon build`` of the repository (pip-installed colcon, no ROS install): the three ROS
package names land in the ament index and the seven executables of the brief under
``lib/<package>/``, where ``ros2 run`` looks for them."""
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ('lowg_rover_sim', 'lowg_snn_controller', 'lowg_evolution')
EXECUTABLES = {
    'lowg_evolution': ('evolve', 'evaluate', 'study'),
    'lowg_snn_controller': ('controller',),
    'lowg_rover_sim': ('sim', 'bench', 'record', 'render'),
}
NOT_SOURCES = ('.git', '.venv', 'venv', 'build', 'install', 'log', 'runs', 'test',
               '__pycache__', '*.egg-info', '.pytest_cache', '.ruff_cache', '*.pyc')


def _colcon() -> str | None:
    beside = Path(sys.executable).parent / 'colcon'
    return str(beside) if beside.is_file() else shutil.which('colcon')


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    colcon = _colcon()
    if colcon is None:
        pytest.skip('colcon is not installed (pip install colcon-common-extensions, in the '
                    '[test] extra)')
    root = tmp_path_factory.mktemp('colcon')
    source = root / 'src' / 'lowg_rover'
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(*NOT_SOURCES))
    env = dict(os.environ, COLCON_HOME=str(root / 'colcon_home'), PYTHONDONTWRITEBYTECODE='1')
    done = subprocess.run(
        [colcon, '--log-base', str(root / 'log'), 'build', '--base-paths', str(root / 'src'),
         '--build-base', str(root / 'build'), '--install-base', str(root / 'install'),
         '--merge-install', '--event-handlers', 'console_direct-'],
        cwd=root, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f'colcon build failed:\n{done.stdout}\n{done.stderr}'
    assert 'Summary: 1 package finished' in done.stdout, done.stdout
    return root / 'install'


def test_ament_index_has_the_three_packages(colcon_install):
    index = colcon_install / 'share' / 'ament_index' / 'resource_index' / 'packages'
    for package in PACKAGES:
        assert (index / package).is_file(), package
        assert (colcon_install / 'share' / package / 'package.xml').is_file(), package


@pytest.mark.parametrize('package, name', [(p, e) for p, names in EXECUTABLES.items()
                                           for e in names])
def test_executable_under_lib_package(colcon_install, package, name):
    path = colcon_install / 'lib' / package / name
    assert path.is_file(), f'{path} missing'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    assert path.read_text().startswith('#!'), f'{path} has no shebang'


def test_data_files_installed(colcon_install):
    share = colcon_install / 'share' / 'lowg_rover_sim'
    assert (share / 'urdf' / 'rover.urdf').is_file()
    assert list((share / 'config').glob('*.yaml'))
    assert (share / 'config' / 'studies' / 'low_gravity.yaml').is_file()


@pytest.mark.parametrize('name', ['record', 'render'])
def test_installed_executable_runs_from_the_install(colcon_install, name, tmp_path):
    """``install/lib/lowg_rover_sim/<name> --help`` imports the installed copy, not the
    source tree (what ``ros2 run`` does after sourcing install/setup.bash)."""
    site = next((colcon_install / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site), PYTHONDONTWRITEBYTECODE='1')
    script = colcon_install / 'lib' / 'lowg_rover_sim' / name
    done = subprocess.run([sys.executable, str(script), '--help'], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f'lowg-{name}' in done.stdout
    where = subprocess.run([sys.executable, '-c', f'import lowg_evolution.tools.{name} as m; '
                            'print(m.__file__)'], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=120)
    assert Path(where.stdout.strip()).is_relative_to(site), where.stdout + where.stderr
