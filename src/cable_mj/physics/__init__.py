"""The physics layer: the paper's system as parameters (:mod:`~cable_mj.physics.params`), its MJCF
model (:mod:`~cable_mj.physics.model`), the analytic twin and its numba kernels, the
cross-check against Eqn 1, scenes of your own (:mod:`~cable_mj.physics.compose`) and the
simulators behind every environment (:mod:`cable_mj.physics.backends`). Nothing here knows
about tasks, policies or reports."""
