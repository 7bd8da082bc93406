"""lowg_snn_controller: evolvable MLP, RNN and stratified SNN controllers (thesis 2.3, 4.1).

Pure numpy, no ROS. Public API: :func:`make_policy`, :func:`policy_from_description`,
:func:`berland_step`, :func:`save_genome`, :func:`load_genome`, :class:`GenomeRecord`,
:class:`GenomeFileError`.
"""
from .genome_file import GenomeFileError, GenomeRecord, load_genome, save_genome
from .neurons import berland_step
from .policy import make_policy, policy_from_description

__all__ = [
    'GenomeFileError',
    'GenomeRecord',
    'berland_step',
    'load_genome',
    'make_policy',
    'policy_from_description',
    'save_genome',
]
