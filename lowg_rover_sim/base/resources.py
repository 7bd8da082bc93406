"""Where the project's data files live: ``config/`` and ``urdf/``.

From a source checkout (``pip install -e .``) they sit beside the packages; after
``colcon build`` or ``pip install .`` they are installed under ``share/lowg_rover_sim/``.
"""
from pathlib import Path
import sys

_REPO_ROOT = Path(__file__).resolve().parents[2]


def resource_path(kind: str, name: str) -> Path:
    """Return the path of ``<kind>/<name>`` (kind: 'config' or 'urdf').

    Raises FileNotFoundError naming every place looked at.
    """
    # source checkout; this interpreter's prefix (pip); the install prefix of this module
    # (colcon: <prefix>/lib/pythonX.Y/site-packages/lowg_rover_sim/base/resources.py)
    here = Path(__file__).resolve().parents
    candidates = [_REPO_ROOT / kind / name,
                  Path(sys.prefix) / 'share' / 'lowg_rover_sim' / kind / name]
    if len(here) > 5:
        candidates.append(here[5] / 'share' / 'lowg_rover_sim' / kind / name)
    try:  # a ROS install: the ament index knows the share directory.
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory('lowg_rover_sim')) / kind / name)
    except Exception:  # noqa: BLE001 - no ament index here, the other places remain
        pass
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    looked = ', '.join(map(str, candidates))
    raise FileNotFoundError(f'{kind}/{name} not found; looked in: {looked}')
