"""Per-object environment arrays under split CPU launches: aerodynamic tables.

A CPU launch over more than 2 x 4096 objects is cut into one slice per thread (avid_warp/stepping.py
``_launch``), and ``_params_rows`` hands each thread the rows a .. b - 1 of the per-object arrays that
live inside ``DynParams`` (the aerodynamic table index, reference area and length, centre of pressure;
SRP's in tests/test_sun_moon_eom.py). A wrong slice gives the second thread the first thread's rows: the
run with AVID_WARP_CPU_THREADS=2 must be bit-identical to the one-thread run, and the drag of each object
that of the cannonball with its own table's CD and reference area.
"""

import math

import numpy as np

from avid_warp import Body, GravityModel, Simulation, Sphere
from avid_warp.constants import WGS84_A
from avid_warp.environment import Aero, AeroCoefficients, ExponentialAtmosphere

N = 9000  # > 2 x 4096: the launch is split between threads


def _leo_population(rng, altitude=300e3):
    u = rng.normal(size=(N, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(u, rng.normal(size=(N, 3)))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    radius = WGS84_A + altitude  # 300 km over the equator, up to 321 km over the poles
    return radius * u, math.sqrt(float(GravityModel.point_mass().mu) / radius) * w


def test_threaded_cpu_launch_with_per_object_aero_tables_is_bit_identical(monkeypatch):
    """N = 9000 objects at 300 km, exponential atmosphere, two constant tables (CD 2.2 with a pitching
    moment, CD 1.4) alternating, each object its own reference area, length and centre of pressure (6DOF:
    the moment and the cop x F torque act): positions, velocities, attitudes, rates and the reported
    accelerations after 30 s are bit-identical with 1 and 2 threads, the threads' slices started past row 0,
    and the first objects' drag at t = 0 is the cannonball -1/2 rho CD S/m |v_rel| v_rel of their own
    CD and S (a cannonball run on the same states: to 1e-12 relative)."""
    from avid_warp import stepping

    rng = np.random.default_rng(11)
    r, v = _leo_population(rng)
    ref_area = rng.uniform(0.5, 5.0, N)
    ref_length = rng.uniform(0.5, 2.0, N)
    cop = rng.uniform(-0.2, 0.2, (N, 3))
    tables = (AeroCoefficients(cd=2.2, cm=-0.05), AeroCoefficients(cd=1.4))
    aero = [Aero(tables[i % 2], ref_area=ref_area[i], ref_length=ref_length[i], cop_body=cop[i]) for i in range(N)]
    body = Body("d", 100.0, shape=Sphere(1.0), inertia=(10.0, 12.0, 14.0))
    starts = []
    real = stepping._params_rows

    def spy(x, a, b):
        starts.append(a)
        return real(x, a, b)

    monkeypatch.setattr(stepping, "_params_rows", spy)
    out = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("AVID_WARP_CPU_THREADS", threads)
        sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", atmosphere=ExponentialAtmosphere())
        sim.add_many(body, r=r, v=v, omega=(1e-3, 0.0, -2e-3), aero=aero)
        out[threads] = sim.run(30.0, record_every=15.0)
    assert max(starts) > 0
    for name in ("position", "velocity", "q", "omega", "acceleration", "angular_acceleration"):
        np.testing.assert_array_equal(getattr(out["2"], name), getattr(out["1"], name), err_msg=name)
    k = 40  # the per-object areas and tables mattered: the drag is each object's own
    ball = Simulation("ECI", GravityModel.point_mass(), device="cpu", atmosphere=ExponentialAtmosphere())
    cd = np.where(np.arange(k) % 2 == 0, 2.2, 1.4)
    ball.add_many(body, r=r[:k], v=v[:k], cd=cd, drag_area=ref_area[:k])
    free = Simulation("ECI", GravityModel.point_mass(), device="cpu")
    free.add_many(body, r=r[:k], v=v[:k])
    gravity = free.run(15.0).acceleration[0]
    drag_ball = ball.run(15.0).acceleration[0] - gravity
    drag_table = out["1"].acceleration[0, :k] - gravity
    assert np.all(np.linalg.norm(drag_ball, axis=-1) > 1e-6)  # 300 km: rho ~ 2e-11 kg/m^3, drag ~ 1e-5 m/s^2
    np.testing.assert_allclose(drag_table, drag_ball, rtol=1e-12, atol=1e-12 * np.abs(drag_ball).max())
