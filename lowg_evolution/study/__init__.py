"""Studies: the thesis' experiments (sections 4.3-4.5, Appendices A-C) as products of runs."""
