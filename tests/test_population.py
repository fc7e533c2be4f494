"""Population arrays: bulk appends, capacity growth, names, failure reporting."""

import numpy as np
import pytest

from avid_warp import Body, Box, GravityModel, Simulation, Sphere
from avid_warp.population import Population
from avid_warp.constants import WGS84_A
from avid_warp.dynamics.integrators import DOP853
from avid_warp.sim import SimulationError

from helpers import MU


def test_bulk_append_and_capacity_growth_keep_every_value(device):
    pop = Population(device, capacity=4, n_user=2)
    rng = np.random.default_rng(0)
    blocks = []
    for n in (3, 1, 9, 40):
        block = {"r": rng.normal(size=(n, 3)) * 7e6, "v": rng.normal(size=(n, 3)) * 7e3,
                 "q": np.tile([0.0, 0.0, np.sin(0.2), np.cos(0.2)], (n, 1)), "omega": rng.normal(size=(n, 3)),
                 "mass": rng.uniform(1, 10, n), "inertia": rng.uniform(1, 2, (n, 3)), "shape_id": 4,
                 "shape_params": np.ones((n, 3)), "bounding_radius": np.full(n, 0.9), "user": rng.normal(size=(n, 2))}
        blocks.append(block)
        pop.append(name=f"b{n}", **block)
    assert pop.obj_count == 53 and pop.obj_capacity == 64
    for field, key in (("obj_r", "r"), ("obj_v", "v"), ("obj_omega", "omega"), ("obj_mass", "mass"), ("obj_user", "user")):
        expected = np.concatenate([b[key] for b in blocks])
        assert np.array_equal(pop.numpy(field), expected), field
    assert np.all(pop.numpy("obj_active") == 1)
    assert pop.name(0) == "b3_0" and pop.name(3) == "b1" and pop.name(52) == "b40_39"
    # slots beyond the live count are inactive and harmless (unit quaternion, unit mass)
    spare = pop.obj_active.numpy()[pop.obj_count:]
    assert np.all(spare == 0) and np.all(pop.obj_mass.numpy()[pop.obj_count:] == 1.0)


def test_add_many_from_arrays_matches_single_adds(device):
    body = Body("deb", 3.0, shape=Box(0.3, 0.2, 0.1))
    n = 100_000
    rng = np.random.default_rng(1)
    r, v = rng.normal(size=(n, 3)) * 7e6, rng.normal(size=(n, 3)) * 7e3
    sim = Simulation(device=device, capacity=16, min_altitude=None)  # random states, many inside the Earth
    sl = sim.add_many(body, r=r, v=v)
    assert (sl.start, sl.stop) == (0, n)
    state = sim.state()
    assert np.array_equal(state["r"], r) and np.array_equal(state["v"], v)
    assert np.allclose(sim.population.numpy("obj_inertia"), body.inertia)
    assert np.allclose(sim.population.numpy("obj_bounding_radius"), body.bounding_radius)
    assert sim.population.obj_capacity >= n


def test_mixed_bodies_bulk_add(device):
    bodies = [Body("a", 1.0, shape=Sphere(0.2)), Body("b", 5.0, shape=Box(1.0, 2.0, 3.0))]
    sim = Simulation(device=device)
    sim.add_many(bodies, r=[[7e6, 0, 0], [0, 7e6, 0]], v=[[0, 7.6e3, 0], [-7.6e3, 0, 0]])
    assert np.array_equal(sim.population.numpy("obj_mass"), [1.0, 5.0])
    assert np.array_equal(sim.population.numpy("obj_shape_id"), [bodies[0].shape_id, bodies[1].shape_id])
    with pytest.raises(ValueError, match="bodies"):
        sim.add_many(bodies, r=np.zeros((3, 3)) + 7e6, v=np.zeros((3, 3)))


def _faller_sim(device, **kwargs):
    # exact="off": a radial fall is a degenerate Kepler orbit; the integrator must handle it
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, exact="off", **kwargs)
    sim.add(Body("ok", 1.0, shape=Sphere(1.0)), r=[7e6, 0, 0], v=[0, 7.546e3, 0])
    sim.add(Body("faller", 1.0, shape=Sphere(1.0)), r=[7e6, 0, 0], v=[0, 0, 0], suborbital=True)
    return sim


def test_radial_fall_reenters_at_the_closed_form_time(device):
    """From rest at r0 a body reaches r after t = sqrt(r0^3 / 2 mu) (sqrt(x (1 - x)) + arccos(sqrt(x))),
    x = r / r0: it stops there (the equator: r = WGS84 a) inside an output interval, is removed, and the
    other object's orbit is the one it has alone."""
    sim = _faller_sim(device)
    traj = sim.run(3600.0, record_every=300.0)
    x = WGS84_A / 7e6
    t_hit = np.sqrt(7e6**3 / (2 * MU)) * (np.sqrt(x * (1 - x)) + np.arccos(np.sqrt(x)))
    ends = sim.ends
    assert list(ends["id"]) == [1] and list(ends["reason"]) == ["reentry"]
    assert abs(ends["time"][0] - t_hit) < 1e-3 and ends["time"][0] % 300.0 > 1.0  # between output times
    np.testing.assert_allclose(np.linalg.norm(sim.population.numpy("obj_r")[1]), WGS84_A, atol=1e-3)
    assert not traj.active[-1, 1] and traj.active[-1, 0] and np.all(np.isfinite(traj.position[:, 0]))
    alone = Simulation("ECI", GravityModel.point_mass(mu=MU), device=device, attitude=False, exact="off")
    alone.add(Body("ok", 1.0, shape=Sphere(1.0)), r=[7e6, 0, 0], v=[0, 7.546e3, 0])
    np.testing.assert_array_equal(alone.run(3600.0, record_every=300.0).position[:, 0], traj.position[:, 0])


def test_fall_through_the_centre_fails_one_object_and_the_run_goes_on(device):
    # without a surface (min_altitude=None) the fall reaches the centre: the step size underflows
    sim = _faller_sim(device, min_altitude=None)
    traj = sim.run(3600.0, record_every=300.0)
    ends = sim.ends
    assert list(ends["id"]) == [1] and list(ends["reason"]) == ["step_underflow"]
    t_centre = np.pi / 2 * np.sqrt(7e6**3 / (2 * MU))  # x -> 0 in the closed form above
    assert abs(ends["time"][0] - t_centre) < 1.0
    assert traj.active[-1, 0] and not traj.active[-1, 1] and np.all(np.isfinite(traj.position[:, 0]))
    assert list(traj.ends["id"]) == [1]
    # opt-in: the first failure raises, with what was recorded before it intact
    sim = _faller_sim(device, min_altitude=None, on_failure="raise")
    with pytest.raises(SimulationError, match="faller") as info:
        sim.run(3600.0, record_every=300.0)
    partial = info.value.partial
    assert len(partial) >= 2 and list(info.value.objects) == [1]
    assert np.all(np.isfinite(partial.position))
    with pytest.raises(ValueError, match="on_failure must be 'deactivate' or 'raise', got 'ignore'"):
        Simulation(device=device, on_failure="ignore")


def test_update_rows_and_deactivate_touch_only_the_named_objects(device):
    sim = Simulation(device=device, attitude=False, exact="off")
    body = Body("b", 2.0, shape=Sphere(0.3))
    r = np.array([[7e6, 0, 0], [0, 7e6, 0], [0, 0, 7e6]], dtype=float)
    v = np.array([[0, 7.6e3, 0], [-7.6e3, 0, 0], [7.6e3, 0, 0]], dtype=float)
    sim.add_many(body, r=r, v=v)
    pop = sim.population
    pop.update_rows("obj_mass", [2], [5.0])
    pop.update_rows("obj_v", [0], [[0.0, 7.6e3, 0.0]])
    assert np.array_equal(pop.numpy("obj_mass"), [2.0, 2.0, 5.0])
    assert np.array_equal(pop.numpy("obj_v")[0], [0.0, 7.6e3, 0.0])
    pop.deactivate([1])
    traj = sim.run(600.0)
    assert np.all(np.isnan(traj.position[-1, 1]))  # removed: reported as NaN, not as a current state
    assert np.array_equal(pop.numpy("obj_r")[1], r[1])  # and kept where it was on the device, not propagated
    assert not traj.active[-1, 1] and traj.active[-1, 0]
    assert not np.array_equal(traj.position[-1, 0], r[0])
    with pytest.raises(IndexError, match="ids"):
        pop.update_rows("obj_mass", [3], [1.0])


def test_field_groups_cover_every_array_once_and_follow_reallocation(device):
    from avid_warp.population import _FIELDS, FIELD_GROUPS

    grouped = [f for fields in FIELD_GROUPS.values() for f in fields]
    assert sorted(grouped) == sorted(list(_FIELDS) + ["obj_user"])  # each array in exactly one group
    sim = Simulation(device=device, attitude=False, capacity=2)
    pop = sim.population
    state = pop.state
    assert state.obj_r is pop.obj_r and pop.model.obj_mass is pop.obj_mass and pop.scratch.obj_h is pop.obj_h
    r = np.array([[7e6, 0, 0], [0, 7e6, 0], [0, 0, 7e6]], dtype=float)
    sim.add_many(Body("b", 2.0, shape=Sphere(0.3)), r=r, v=[[0, 7.6e3, 0], [-7.6e3, 0, 0], [7.6e3, 0, 0]])
    assert pop.obj_capacity >= 3 and state is pop.state and state.obj_r is pop.obj_r  # same group, new array
    np.testing.assert_array_equal(state.numpy()["obj_r"], r)
    assert "[m]" in pop.state.describe()["obj_r"] and "[kg]" in pop.model.describe()["obj_mass"]
    with pytest.raises(AttributeError, match="state has no field 'obj_mass'"):
        pop.state.obj_mass


def test_each_group_owns_exactly_its_arrays_and_keeps_them_through_growth(device):
    from avid_warp.population import (FIELD_GROUPS, CollisionBookkeeping, IntegratorScratch, PopulationModel,
                                      PopulationState)

    pop = Population(device, capacity=2, n_user=2)
    classes = {"model": PopulationModel, "state": PopulationState, "scratch": IntegratorScratch,
               "collision": CollisionBookkeeping}
    for name, cls in classes.items():
        group = getattr(pop, name)
        assert type(group) is cls and group.fields == FIELD_GROUPS[name]
        owned = {k for k, v in vars(group).items() if hasattr(v, "dtype") and hasattr(v, "shape")}
        assert owned == set(FIELD_GROUPS[name]), name  # the group holds exactly its arrays
        assert all(getattr(pop, f) is getattr(group, f) for f in group.fields)  # the flat view delegates
        assert "obj_r" not in vars(pop) and not any(f in vars(pop) for f in group.fields)  # nothing copied
    groups_before = pop.groups
    rng = np.random.default_rng(5)
    n = 5  # more than the capacity: every group reallocates
    omega, user = rng.normal(size=(n, 3)), rng.normal(size=(n, 2))
    pop.append(r=rng.normal(size=(n, 3)) * 7e6, v=rng.normal(size=(n, 3)), q=(0, 0, 0, 1), omega=omega, mass=2.0,
               inertia=(1, 2, 3), shape_id=1, shape_params=(0.5, 0, 0), bounding_radius=0.5, user=user, group=4,
               no_collide_until=7.5)
    pop.update_rows("obj_h", [1], [3.0])
    pop.append(r=rng.normal(size=(n, 3)) * 7e6, v=rng.normal(size=(n, 3)), q=(0, 0, 0, 1), omega=omega, mass=1.0,
               inertia=(1, 1, 1), shape_id=1, shape_params=(0.5, 0, 0), bounding_radius=0.5, name="more")
    assert pop.obj_capacity == 16 and pop.groups == groups_before  # the same group objects
    for name, group in pop.groups.items():
        assert group.capacity == 16 and group.count == 10
        assert all(getattr(group, f).shape[0] == 16 for f in group.fields), name
    np.testing.assert_array_equal(pop.state.numpy()["obj_omega"][:n], omega)
    np.testing.assert_array_equal(pop.model.numpy()["obj_user"][:n], user)
    np.testing.assert_array_equal(pop.collision.numpy()["obj_no_collide_until"], [7.5] * n + [-np.inf] * n)
    np.testing.assert_array_equal(pop.collision.numpy()["obj_group"], [4] * n + [-1] * n)
    np.testing.assert_array_equal(pop.scratch.numpy()["obj_h"], [0, 3.0] + [0.0] * 8)


def test_describe_gives_unit_frame_shape_and_dtype_of_every_field(device):
    pop = Population(device, capacity=1)
    for group in pop.groups.values():
        text = group.describe()
        assert set(text) == set(group.fields)
        for field, line in text.items():
            assert "shape (obj_capacity" in line and group.FIELDS[field].dtype in line, line
            assert field in type(group).__doc__  # the class docstring lists its arrays
    assert "[m]" in pop.state.describe()["obj_r"] and "simulation frame" in pop.state.describe()["obj_r"]
    assert "[rad/s]" in pop.state.describe()["obj_omega"] and "body axes" in pop.state.describe()["obj_omega"]
    assert "[kg m^2]" in pop.model.describe()["obj_inertia"] and "[s]" in pop.scratch.describe()["obj_h"]
    assert "[s]" in pop.collision.describe()["obj_no_collide_until"]
    assert "(obj_capacity, n_user)" in pop.model.describe()["obj_user"]


def test_rk4_stops_a_radial_fall_at_the_closed_form_time(device):
    """The fixed-step path redoes the step that ends below the ground up to its crossing."""
    sim = _faller_sim(device)
    traj = sim.run(1200.0, record_every=600.0, integrator="rk4", dt=5.0)
    x = WGS84_A / 7e6
    t_hit = np.sqrt(7e6**3 / (2 * MU)) * (np.sqrt(x * (1 - x)) + np.arccos(np.sqrt(x)))
    assert list(sim.ends["id"]) == [1] and list(sim.ends["reason"]) == ["reentry"]
    assert abs(sim.ends["time"][0] - t_hit) < 1e-3 and sim.ends["time"][0] % 5.0 > 0.1  # inside a step
    np.testing.assert_allclose(np.linalg.norm(sim.population.numpy("obj_r")[1]), WGS84_A, atol=1e-2)
    assert traj.active[-1, 0] and not traj.active[-1, 1]


def test_check_integration_of_a_subset_settles_only_its_objects(device):
    sim = _faller_sim(device, min_altitude=None)
    sim.add(Body("other", 1.0, shape=Sphere(1.0)), r=[0, 7e6, 0], v=[-7.546e3, 0, 0])
    integ = DOP853()
    sim.advance_subset(integ, [1], 0.0, 1200.0)  # the faller alone: through the centre, the step underflows
    assert list(sim.check_integration(0.0, ids=[0, 1])) == [1]
    assert list(sim.ends["reason"]) == ["step_underflow"] and list(sim.ends["id"]) == [1]
    assert list(sim.population.numpy("obj_active")) == [1, 0, 1]
    assert sim.check_integration(0.0).size == 0  # settled: nothing left to report


def test_reentry_height_is_the_geodetic_height_near_the_ground(device):
    """The kernels' height (|x| less the spheroid's radius along x) against the host's geodetic altitude:
    they part by at most |h| (1 - cos 0.19 deg) = 5.6e-6 |h| (6 mm at 1 km, 0.56 m at 100 km), 0 on the ground."""
    import warp as wp  # noqa: PLC0415 - the test itself launches a kernel

    from avid_warp.constants import WGS84_F
    from avid_warp.dynamics.surface import geodetic_altitude
    from avid_warp.kernels.population import ellipsoid_radius

    @wp.kernel
    def heights(x: wp.array(dtype=wp.vec3d), a: wp.float64, f: wp.float64, out: wp.array(dtype=wp.float64)):
        i = wp.tid()
        out[i] = wp.length(x[i]) - ellipsoid_radius(x[i], a, f)

    rng = np.random.default_rng(5)
    lat = np.arcsin(rng.uniform(-1, 1, 400))
    lon = rng.uniform(-np.pi, np.pi, 400)
    h = np.concatenate([rng.uniform(-1e3, 1e3, 200), rng.uniform(99e3, 101e3, 200)])
    e2 = WGS84_F * (2 - WGS84_F)
    n_rad = WGS84_A / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    x = np.stack([(n_rad + h) * np.cos(lat) * np.cos(lon), (n_rad + h) * np.cos(lat) * np.sin(lon),
                  (n_rad * (1 - e2) + h) * np.sin(lat)], 1)
    np.testing.assert_allclose(geodetic_altitude(x), h, atol=1e-6)  # the host reference itself
    out = wp.zeros(400, dtype=wp.float64, device=device)
    wp.launch(heights, dim=400, inputs=[wp.array(x, dtype=wp.vec3d, device=device), WGS84_A, WGS84_F, out],
              device=device)
    err = np.abs(out.numpy() - h)
    assert np.all(err <= 5.7e-6 * np.abs(h) + 1e-6)
