"""The host shortcuts of loading and building members (issue 19): the surface screen that skips the exact
geodetic inverse for rows that clear the floor, the device-filled population arrays; each against the
exact path and an independent reference (astropy's WGS84 inverse)."""

import numpy as np
import pytest

from avid_warp.constants import EGM2008_GM, WGS84_A
from avid_warp.dynamics import surface


def _states(rng, n, floor):
    """Positions [m] and inertial velocities [m/s] (n, 3) whose altitudes and periapses straddle ``floor``
    [m] by up to +-2 km (and a few exactly at the bound |r| - a = floor + margin)."""
    u = rng.standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = u * (WGS84_A + floor + rng.uniform(-25e3, 2e3, n))[:, None]
    r[:4] = u[:4] * (WGS84_A + floor + surface.SCREEN_MARGIN)
    t = np.cross(u, rng.standard_normal((n, 3)))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    speed = np.sqrt(EGM2008_GM / np.linalg.norm(r, axis=1)) * rng.uniform(0.9, 1.45, n)
    v = t * speed[:, None] + u * rng.uniform(-300.0, 300.0, n)[:, None]
    v[4:8] = t[4:8] * np.sqrt(EGM2008_GM / np.linalg.norm(r[4:8], axis=1))[:, None]  # circular: e ~ 1e-16
    v[8:10] = u[8:10] * 11e3 + t[8:10] * 1e-3  # nearly radial, escaping (outward) ...
    v[10:12] = -u[10:12] * 11e3 + t[10:12] * 30.0  # ... and falling in
    return r, v


def _message(fn, *args, **kwargs):
    try:
        fn(*args, **kwargs)
    except ValueError as exc:
        return str(exc)
    return None


def _exact_message(r, v, floor, suborbital):
    """The refusal of the unscreened test (exact geodetic inverse on every row), or None."""
    def refuse(values, text):
        rows = np.flatnonzero(values < floor)
        if not rows.size:
            return None
        more = f" ({rows.size} rows in all)" if rows.size > 1 else ""
        return f"object 'x_{rows[0]}' (row {rows[0]}) " + text.format(float(values[rows[0]]), floor) + more

    msg = refuse(surface.geodetic_altitude(r), "is at a geodetic altitude of {:.6g} m, below min_altitude = {:g} m "
                 "(inside the Earth?); check the unit (m) and frame of r, or lower Simulation(min_altitude=...)")
    if msg is not None or suborbital:
        return msg
    return refuse(surface.periapsis_altitude(r, v, EGM2008_GM), "has an orbit whose periapsis is at a geodetic "
                  "altitude of {:.6g} m, below min_altitude = {:g} m: it meets the Earth; pass suborbital=True for a "
                  "sub-orbital start (launch, missile, re-entry)")


@pytest.mark.parametrize("floor", [0.0, 120e3, -5e3])
@pytest.mark.parametrize("suborbital", [False, True])
def test_screened_surface_checks_refuse_as_the_exact_ones(floor, suborbital):
    rng = np.random.default_rng(int(floor) % 97 + suborbital)
    for trial in range(20):
        r, v = _states(rng, 40, floor)
        keep = rng.uniform(size=40) < (0.9 if trial % 2 else 0.2)  # some sets pass the position test
        r[keep] *= (1.0 + 30e3 / WGS84_A)
        kwargs = {"frame": "ECI", "earth_omega": 7.292115e-5, "mu": EGM2008_GM, "min_altitude": floor,
                  "suborbital": suborbital, "names": lambda i: f"x_{i}"}
        assert _message(surface.check_states, r, v, **kwargs) == _exact_message(r, v, floor, suborbital)


@pytest.mark.parametrize("floor", [0.0, 150e3])
def test_screened_orbit_checks_refuse_as_the_exact_ones(floor):
    """States above the floor on orbits whose periapses straddle it (apoapsis states, vis-viva)."""
    rng = np.random.default_rng(11)
    kinds = {"none": 0, "orbit": 0}
    for trial in range(30):
        n = 30
        u = rng.standard_normal((n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        t = np.cross(u, rng.standard_normal((n, 3)))
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        ra = WGS84_A + floor + rng.uniform(100e3, 900e3, n)
        rp = WGS84_A + floor + rng.uniform(-30e3, 30e3, n) + (trial % 3) * 25e3  # the flattening: 21 km
        speed = np.sqrt(2.0 * EGM2008_GM * rp / (ra * (ra + rp)))  # vis-viva at the apoapsis
        r, v = u * ra[:, None], t * speed[:, None]
        kwargs = {"frame": "ECI", "earth_omega": 7.292115e-5, "mu": EGM2008_GM, "min_altitude": floor,
                  "suborbital": False, "names": lambda i: f"x_{i}"}
        got = _message(surface.check_states, r, v, **kwargs)
        assert got == _exact_message(r, v, floor, False)
        kinds["none" if got is None else "orbit"] += 1
        assert got is None or "has an orbit whose periapsis" in got
    assert min(kinds.values()) >= 5  # both outcomes were tested


def test_screened_altitude_is_exact_near_the_floor_and_a_lower_bound_elsewhere():
    from astropy import units as u
    from astropy.coordinates import EarthLocation

    rng = np.random.default_rng(5)
    d = rng.standard_normal((200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = d * rng.uniform(WGS84_A - 30e3, WGS84_A + 800e3, 200)[:, None]
    r[0] = np.nan
    floor = 100e3
    h = surface._screened_altitude(r, floor)
    exact = EarthLocation.from_geocentric(*r[1:].T, unit=u.m).to_geodetic("WGS84").height.to_value(u.m)
    bound = np.linalg.norm(r[1:], axis=1) - WGS84_A
    near = bound < floor + surface.SCREEN_MARGIN
    assert near.any() and (~near).any() and np.isnan(h[0])
    np.testing.assert_allclose(h[1:][near], exact[near], atol=1e-6)  # exact where the floor may be crossed
    np.testing.assert_allclose(h[1:][~near], bound[~near], rtol=1e-14)  # the bound |r| - a elsewhere
    assert np.all(exact[~near] >= h[1:][~near] - 1e-6)
    assert np.all(exact[~near] > floor)


def test_circular_and_escaping_orbits_take_the_same_branches_as_the_closed_forms():
    r = np.array([[WGS84_A + 500e3, 0.0, 0.0], [0.0, 0.0, 7.0e6], [7.0e6, 0.0, 0.0]])
    vc = np.sqrt(EGM2008_GM / r[0, 0])
    # circular; unbound and leaving (its current position is the lowest); unbound, still approaching periapsis
    v = np.array([[0.0, vc, 0.0], [0.0, 11.5e3, 300.0], [-50.0, 12e3, 0.0]])
    exact = surface.periapsis_altitude(r, v, EGM2008_GM)
    assert exact[0] == pytest.approx(r[0, 0] - WGS84_A, abs=1e-6)  # the equator: r_p - a
    assert exact[1] == pytest.approx(surface.geodetic_altitude(r[1])[0])  # on the axis: |z| - b
    assert exact[1] == pytest.approx(7.0e6 - 6356752.314245, abs=1e-6)
    for floor in (0.0, 400e3, 640e3):
        low = surface._periapsis_altitude(r, v, EGM2008_GM, floor)
        assert np.array_equal(low < floor, exact < floor) and np.all(low <= exact + 1e-6)
        near = exact < floor + 25e3  # the bound is within the 21 km flattening of the exact value
        np.testing.assert_allclose(low[near], exact[near], atol=1e-6)


def test_population_arrays_hold_their_fill_values_after_growth():
    from avid_warp.population import Population, _FIELDS

    pop = Population("cpu", capacity=4)
    pop.append(r=np.full((3, 3), 7e6), v=np.zeros((3, 3)), q=(0.0, 0.0, 0.0, 1.0), omega=(0.0, 0.0, 0.1), mass=2.0,
               inertia=(1.0, 2.0, 3.0), shape_id=0, shape_params=(0.5, 0.0, 0.0), bounding_radius=0.5, name="a")
    pop.reserve(9)  # grown: the live rows copied, the new ones filled
    assert pop.obj_capacity == 16
    for field, spec in _FIELDS.items():
        arr = getattr(pop, field).numpy()
        want = np.empty((13,) + spec.trailing)
        want[...] = spec.fill
        np.testing.assert_array_equal(arr[3:], want, err_msg=field)
    np.testing.assert_array_equal(pop.numpy("obj_mass"), [2.0] * 3)
    np.testing.assert_array_equal(pop.numpy("obj_inertia"), [[1.0, 2.0, 3.0]] * 3)
    assert pop.numpy("obj_shape_id").dtype == np.int32 and np.all(pop.numpy("obj_active") == 1)


def test_population_names_in_bulk_are_those_of_name():
    from avid_warp.population import Population

    pop = Population("cpu", capacity=4)
    for n, name in ((1, "sat"), (7, "debris"), (1, "probe"), (5, "m1_debris")):
        pop.append(r=np.full((n, 3), 7e6), v=np.zeros((n, 3)), q=(0.0, 0.0, 0.0, 1.0), omega=(0.0, 0.0, 0.0),
                   mass=1.0, inertia=(1.0, 1.0, 1.0), shape_id=0, shape_params=(0.1, 0.0, 0.0), bounding_radius=0.1,
                   name=name)
    for stop in (0, 1, 2, 8, 9, 10, 14, None, 100):
        want = [pop.name(i) for i in range(pop.obj_count if stop is None else min(stop, pop.obj_count))]
        assert pop.names(stop) == want
    assert pop.names()[:3] == ["sat", "debris_0", "debris_1"] and pop.names()[-1] == "m1_debris_4"


def test_population_append_fills_broadcast_columns_and_copies_the_others():
    from avid_warp.population import Population

    rng = np.random.default_rng(3)
    pop = Population("cpu", capacity=2)
    r = 7e6 + rng.uniform(-1e5, 1e5, (6, 3))
    q = rng.standard_normal((6, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pop.append(r=r[:2], v=np.ones((2, 3)), q=q[:2], omega=(0.0, 0.0, 0.0), mass=3.0, inertia=(1.0, 2.0, 3.0),
               shape_id=2, shape_params=(0.5, 0.25, 0.125), bounding_radius=0.6, name="a", member=4)
    pop.append(r=r[2:], v=-np.ones((4, 3)), q=(0.0, 0.0, 0.0, 1.0), omega=rng.standard_normal((4, 3)),
               mass=np.arange(1.0, 5.0), inertia=(4.0, 5.0, 6.0), shape_id=np.array([0, 1, 2, 3]),
               shape_params=(1.0, 0.0, 0.0), bounding_radius=1.0, name="b", no_collide_until=12.5)
    np.testing.assert_array_equal(pop.numpy("obj_r"), r)
    np.testing.assert_array_equal(pop.numpy("obj_q"), np.vstack([q[:2], np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))]))
    np.testing.assert_array_equal(pop.numpy("obj_mass"), [3.0, 3.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(pop.numpy("obj_inertia"), [[1.0, 2.0, 3.0]] * 2 + [[4.0, 5.0, 6.0]] * 4)
    np.testing.assert_array_equal(pop.numpy("obj_shape_id"), [2, 2, 0, 1, 2, 3])
    np.testing.assert_array_equal(pop.numpy("obj_member"), [4, 4, -1, -1, -1, -1])
    np.testing.assert_array_equal(pop.numpy("obj_no_collide_until"), [-np.inf] * 2 + [12.5] * 4)
    np.testing.assert_array_equal(pop.numpy("obj_v")[2:], -np.ones((4, 3)))
    assert pop.obj_capacity == 8 and pop.obj_active.numpy()[6:].tolist() == [0, 0]


def test_exact_reserve_allocates_the_count_and_later_growth_doubles():
    from avid_warp.population import Population

    pop = Population("cpu", capacity=4)
    pop.reserve(13, exact=True)
    assert pop.obj_capacity == 13 and pop.obj_r.shape == (13,) and pop.obj_user.shape == (13, 1)
    pop.reserve(10, exact=True)  # already room: nothing changes
    assert pop.obj_capacity == 13
    pop.append(r=np.full((14, 3), 7e6), v=np.zeros((14, 3)), q=(0.0, 0.0, 0.0, 1.0), omega=(0.0, 0.0, 0.0),
               mass=1.0, inertia=(1.0, 1.0, 1.0), shape_id=0, shape_params=(0.1, 0.0, 0.0), bounding_radius=0.1,
               name="d")
    assert pop.obj_capacity == 26 and pop.obj_count == 14
    np.testing.assert_array_equal(pop.numpy("obj_r"), np.full((14, 3), 7e6))
