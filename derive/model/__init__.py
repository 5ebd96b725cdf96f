"""Stage 1, the model: robot description and the symbolic dynamics; no CasADi, no C.

The description: the parameter table (``params``), the link record (``chain``) with its joint
terms (``joint_terms``) and payload (``payload``), the rules input obeys (``validate``), the
controller and the whole robot (``spec``) and their TOML files (``robotfile``); then the
symbolic model (``dynamics``, ``regressor``), the URDF / MJCF importers and ``sensors``.
"""
