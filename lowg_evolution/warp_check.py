"""The commands' check of ``--physics``/``--device`` before any work: one line for what is
wrong (a device without Warp, Warp with an option that runs on MuJoCo C, the extra not
installed, a device this machine lacks), a note when Warp's CPU device is chosen (it
exists for tests: slower than MuJoCo C)."""
import sys

from lowg_rover_sim.base.cli import UserError


def check_warp(physics: str, device: str | None, command: str,
               on_mujoco: dict[str, bool]) -> str | None:
    """The checked Warp device name for ``physics`` 'warp' (None for MuJoCo C); UserError
    otherwise. ``on_mujoco``: flag -> whether given, of the options that run on MuJoCo C
    (``--graph``, ``--ray``). Notes the CPU device and the first compile on stderr."""
    if physics != 'warp':
        if device is not None:
            raise UserError('--device needs --physics warp (MuJoCo C runs on the CPU)')
        return None
    for flag, given in on_mujoco.items():
        if given:
            raise UserError(f'--physics warp evaluates on one Warp device; {flag} evaluates '
                            'on MuJoCo C: choose one')
    from lowg_rover_sim.warp_physics import check_device

    try:
        device = check_device(device)
    except (ImportError, ValueError) as error:
        raise UserError(str(error)) from None
    if device == 'cpu':
        print(f"{command}: note: --physics warp on Warp's CPU device: for tests, slower "
              'than MuJoCo C; use --device cuda on a machine with an NVIDIA GPU',
              file=sys.stderr)
    print(f"{command}: note: MuJoCo Warp compiles its kernels on first use (about 40 s on "
          "a CPU; kept in Warp's kernel cache for later runs)", file=sys.stderr)
    return device
