"""Force and torque terms: each physical effect is one composable Warp function.

A term is a ``@wp.func`` taking ``avid_warp.kernels.dynamics.TermInput`` and returning
``avid_warp.kernels.dynamics.Wrench`` (force in the simulation frame [N], torque in body axes
[N m]). Gravity (and its gradient torque) is configured by the simulation's ``GravityModel``;
anything else is added as a term, without editing the package::

    import warp as wp
    from avid_warp.kernels.dynamics import TermInput, Wrench

    @wp.func
    def radial_thrust(x: TermInput) -> Wrench:
        out = Wrench()
        out.force = x.user[x.obj, 0] * wp.normalize(x.r)   # user column 0: thrust [N]
        out.torque = wp.vec3d()
        return out

    sim = avid_warp.Simulation(terms=[avid_warp.ForceTerm(radial_thrust, n_user=1)])

Per-object parameters of user terms live in the population's ``obj_user`` table (one row per
object; ``sim.add(..., user=[...])``). See examples/user_force.py for a drag term.
"""

from dataclasses import dataclass

from ..device import init_warp


@dataclass(frozen=True)
class ForceTerm:
    """A user force/torque term.

    func:   a Warp function ``f(x: TermInput) -> Wrench``.
    name:   label for logs (default: the function's name).
    n_user: number of per-object parameter columns the term reads from ``x.user`` (columns are
            shared by all terms of a simulation: give each term its own column indices).
    """

    func: object
    name: str = ""
    n_user: int = 0

    def __post_init__(self):
        init_warp()
        from ..kernels.dynamics import zero_wrench  # lazy: Warp kernels (0.3-0.5 s)

        if not isinstance(self.func, type(zero_wrench)):
            raise TypeError(f"ForceTerm.func must be a @wp.func, got {type(self.func).__name__}")
        if not isinstance(self.n_user, int) or self.n_user < 0:
            raise ValueError(f"ForceTerm.n_user must be an int >= 0, got {self.n_user!r}")
        if not self.name:
            object.__setattr__(self, "name", self.func.key)


_KERNEL_CACHE = {}
"""Compiled kernels per tuple of term functions. The key holds the functions themselves (a
``wp.Function`` hashes by identity), not their ``id()``: an id is reused once its function is
collected, and would hand the next function the kernels of the old one. The cache keeps every term
function it has compiled alive, as the compiled Warp module does anyway."""


def kernels_for(terms):
    """(dop853_interval, rk4_steps, evaluate_rates, exact_interval) compiled with ``terms``; cached per
    tuple of term functions.

    All simulations without user terms share one Warp module, so it compiles once per machine.
    """
    init_warp()
    key = tuple(term.func for term in terms)
    if key not in _KERNEL_CACHE:
        from ..kernels import dynamics, integrate  # lazy: Warp kernels (0.3-0.5 s)

        composed = dynamics.compose_terms([term.func for term in terms])
        derivative, angular_kick = dynamics.make_derivative(composed)
        _KERNEL_CACHE[key] = integrate.make_integrators(derivative, angular_kick)
    return _KERNEL_CACHE[key]
