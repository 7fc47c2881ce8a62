"""Validation of the model against its reference model and the published results.

Modules (none imports OpenSim or matplotlib at import time):

* :mod:`.reference_data`: published values the results are compared with (contact forces,
  glenoid dimensions), with their sources.
* :mod:`.opensim_reference`: the reference OpenSim model (thoracoscapular shoulder model,
  Seth et al. 2019) loaded with OpenSim from PyPI; ISB frames, the reference lines of each
  muscle element, poses and moment arms. ``import opensim`` happens only when it is used, and
  a missing OpenSim raises :class:`~.opensim_reference.OpenSimUnavailable` with the install
  command.
* :mod:`.moment_arms`: the project's moment arms against OpenSim's at the same physical poses,
  with the agreement the documentation claims.
* :mod:`.contact`: contact-force values of the paper's motions next to the published ranges.
* :mod:`.findings`: the paper's qualitative findings as measured quantities with thresholds.
* :mod:`.sensitivity`: how the peak contact force and the end-range anterior margin change
  with k, the head radius, the rhythm ratio and the body mass.
* :mod:`.modes`: the load-sharing modes (paper, constrained, penalty) along the paper's
  motions: contact forces, directions, where the stability region is out of reach, the
  stability demand and the penalty-weight sweep.
* :mod:`.report`: ``docs/validation.md`` and ``docs/figures/*.png`` (``tools/validate.py``).
"""
