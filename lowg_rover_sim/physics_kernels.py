"""Compiled (numba) stepping of the Gymnasium tasks, free of the GIL; see :mod:`.physics`.

The loop over environments calls MuJoCo's C functions (``mj_setState``, ``mj_step``,
``mj_rnePostConstraint``, ``mj_getState``, ``mju_copy``) through ctypes from a numba
``nogil`` function, so that physics threads never wait on each other for the GIL between
two ``mj_step`` calls. The calls and their order are exactly those of the Python loop,
so the results are the same bits (tested).

An engine error (``mju_error``: a MuJoCo bug or a broken model, never an instability,
which MuJoCo reports as a warning and the vector env as a failed episode) cannot become
a Python exception on this path: MuJoCo prints it and ends the process, where the
Python loop would raise it.
"""
import ctypes
import glob
import os

import mujoco
import numba
import numpy as np

INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION.value
CTRL = mujoco.mjtState.mjSTATE_CTRL.value


def _mujoco_library() -> ctypes.CDLL:
    """The libmujoco the Python bindings loaded (it sits beside them)."""
    folder = os.path.dirname(mujoco.__file__)
    for pattern in ('libmujoco.so*', 'libmujoco*.dylib', 'mujoco.dll'):
        found = sorted(glob.glob(os.path.join(folder, pattern)))
        if found:
            return ctypes.CDLL(found[0])
    raise OSError(f'no libmujoco beside the mujoco bindings in {folder} '
                  '(expected the library of the mujoco wheel)')


def _function(library: ctypes.CDLL, name: str, *argtypes):
    function = getattr(library, name)
    function.argtypes, function.restype = list(argtypes), None
    return function


_lib = _mujoco_library()
_ptr, _int = ctypes.c_size_t, ctypes.c_int  # pointers travel as addresses
_mj_step = _function(_lib, 'mj_step', _ptr, _ptr)
_mj_rne_post_constraint = _function(_lib, 'mj_rnePostConstraint', _ptr, _ptr)
_mj_set_state = _function(_lib, 'mj_setState', _ptr, _ptr, _ptr, _int)
_mj_get_state = _function(_lib, 'mj_getState', _ptr, _ptr, _ptr, _int)
_mju_copy = _function(_lib, 'mju_copy', _ptr, _ptr, _int)


@numba.njit(nogil=True)
def step_rows(model, data, frame_skip, positions, envs, states, efforts, post,
              cfrc_ext_from, cfrc_ext_size, cfrc_ext_to, xpos_from, xpos_to,
              sensors_from, sensors_size, sensors_to):
    """Step environments ``envs`` (their ``states`` rows, ``efforts[positions]``) by one
    control step in the MjData at address ``data``, as ``ThreadedPhysics._run`` does.

    ``*_from`` are addresses inside that MjData (its ``cfrc_ext``, the main body's
    ``xpos``, ``sensordata``); ``*_to`` the (N, ...) buffers their rows are copied to.
    """
    for k in range(envs.size):
        i = envs[k]
        _mj_set_state(model, data, states[i].ctypes.data, INTEGRATION)
        _mj_set_state(model, data, efforts[positions[k]].ctypes.data, CTRL)
        for _ in range(frame_skip):
            _mj_step(model, data)
        if post:
            _mj_rne_post_constraint(model, data)
            _mju_copy(cfrc_ext_to[i].ctypes.data, cfrc_ext_from, cfrc_ext_size)
        _mj_get_state(model, data, states[i].ctypes.data, INTEGRATION)
        _mju_copy(xpos_to[i].ctypes.data, xpos_from, 3)
        if sensors_size > 0:
            _mju_copy(sensors_to[i].ctypes.data, sensors_from, sensors_size)


def run(physics, d: mujoco.MjData, positions: np.ndarray, envs: np.ndarray,
        efforts: np.ndarray, buf) -> None:
    """``step_rows`` for a :class:`~.physics.ThreadedPhysics` chunk."""
    m = physics.model
    cfrc_ext = buf.cfrc_ext if buf.cfrc_ext is not None else buf.sensordata
    step_rows(m._address, d._address, physics.frame_skip, positions, envs, physics.rows,
              efforts, physics.post, d.cfrc_ext.ctypes.data, m.nbody * 6, cfrc_ext,
              d.xpos[physics.main_body].ctypes.data, buf.main_xpos,
              d.sensordata.ctypes.data, m.nsensordata, buf.sensordata)
