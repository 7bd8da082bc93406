"""The registry of the SNN's neuron models (thesis 2.3): name -> ``'module:Class'``.

A neuron model is one file, a :class:`~.neurons.NeuronModel` subclass with its
``param_names``, ``state_names``, ``initial_state``, ``step`` and ``settings`` (a frozen
dataclass on :class:`~.sections.Section`, the ``neurons.<name>`` section of
``controllers.yaml``, each field with its default and docstring), plus one entry in
:data:`NEURON_MODELS`. The settings schema (``ControllerConfig.neurons``), the
``snn.neuron_model`` check and :func:`~.neurons.make_neuron_model` all read this table.
"""
from __future__ import annotations

import functools
import importlib

NEURON_MODELS = {
    'berland': 'lowg_snn_controller.neurons:BerlandNeuron',
    'izhikevich': 'lowg_snn_controller.neurons:IzhikevichNeuron',
    'lif': 'lowg_snn_controller.neurons:LeakyIntegrateFireNeuron',
}
"""Neuron model name (``snn.neuron_model``) -> ``'module:Class'``."""


@functools.cache
def neuron_model_classes() -> dict[str, type]:
    """Name -> the model's class, each imported once, in :data:`NEURON_MODELS`' order."""
    classes = {}
    for name, where in NEURON_MODELS.items():
        module, _, cls = where.partition(':')
        classes[name] = getattr(importlib.import_module(module), cls)
    return classes
