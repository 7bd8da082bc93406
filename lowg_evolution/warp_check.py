"""The commands' check of ``--physics warp`` before any work: one line for what is wrong
(the extra not installed, a device this machine lacks), a note when Warp's CPU device is
chosen (it exists for tests: slower than MuJoCo C)."""
import sys

from lowg_rover_sim.base.cli import UserError


def check_warp(device: str | None, command: str = 'lowg-evolve') -> str:
    """The checked device name (UserError otherwise); notes the CPU device on stderr."""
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
