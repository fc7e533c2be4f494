"""Equations of motion and their solvers: force terms, gravity, integrators, exact solutions
(Kepler, torque-free rotation), Lambert, and the Earth's-surface checks of initial states."""
