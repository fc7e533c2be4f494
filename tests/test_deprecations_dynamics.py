"""Old dynamics and Population names still work for one release, with a warning, and give exactly what
the new names give: the device arrays obj_w / obj_radius / obj_nocollide_until (attributes and field
strings), Population.append(w=, radius=, nocollide_until=), update_rows(rows=), deactivate(rows=),
Simulation.advance_dense(dense_dt=), torque_free.propagate / propagate_device / omega_period
(q_body_to_frame=, omega_body=), attitude.rate_relative(omega_body=), and TermInput.w (a Warp struct
field: it cannot warn, it holds the same value as TermInput.omega)."""

import numpy as np
import pytest
import warp as wp

import avid_warp as aw
from avid_warp import attitude as att
from avid_warp.dynamics import torque_free as tf
from avid_warp.kernels.dynamics import TermInput, Wrench
from avid_warp.population import RENAMED_FIELDS, Population

pytestmark = pytest.mark.filterwarnings("default::avid_warp._deprecated.AvidWarpDeprecationWarning")

OLD_FIELDS = {"obj_w": "obj_omega", "obj_radius": "obj_bounding_radius", "obj_nocollide_until": "obj_no_collide_until"}
R = np.array([[7.0e6, 0.0, 0.0], [0.0, 7.1e6, 0.0]])
V = np.array([[0.0, 7.5e3, 0.0], [-7.4e3, 0.0, 0.0]])
OMEGA = np.array([[0.01, -0.02, 0.03], [0.2, 0.1, -0.05]])


def _columns(**changes):
    new = dict(r=R, v=V, q=(0.0, 0.0, 0.0, 1.0), omega=OMEGA, mass=[1.0, 2.0], inertia=(1.0, 2.0, 3.0), shape_id=0,
               shape_params=(0.4, 0.0, 0.0), bounding_radius=[0.4, 0.6], group=3, no_collide_until=12.5)
    new.update(changes)
    return new


def _filled(device, **columns):
    pop = Population(device, capacity=2)
    pop.append(name="x", **(columns or _columns()))
    return pop


def test_the_table_of_renamed_fields():
    assert RENAMED_FIELDS == OLD_FIELDS


def test_old_array_attributes_warn_and_are_the_new_arrays(device):
    pop = _filled(device)
    for old, new in OLD_FIELDS.items():
        with pytest.deprecated_call(match=rf"Population\.{old} is deprecated; use Population\.{new}"):
            assert getattr(pop, old) is getattr(pop, new)
        group = getattr(pop, "state" if new == "obj_omega" else "model" if new == "obj_bounding_radius" else "collision")
        with pytest.deprecated_call(match=rf"{old} is deprecated; use \w+\.{new}"):
            assert getattr(group, old) is getattr(group, new)
    replacement = wp.clone(pop.obj_omega)
    with pytest.deprecated_call(match="obj_omega"):
        pop.obj_w = replacement  # writing through the old name sets the new one
    assert pop.obj_omega is replacement


def test_old_field_strings_warn_and_map(device):
    pop = _filled(device)
    for old, new in OLD_FIELDS.items():
        with pytest.deprecated_call(match=rf"Population field '{old}' is deprecated; use '{new}'"):
            np.testing.assert_array_equal(pop.numpy(old), pop.numpy(new))
    twin = _filled(device)
    with pytest.deprecated_call(match="'obj_bounding_radius'"):
        pop.set_numpy("obj_radius", np.array([1.5, 2.5]))
    twin.set_numpy("obj_bounding_radius", np.array([1.5, 2.5]))
    with pytest.deprecated_call(match="'obj_omega'"):
        pop.update_rows("obj_w", [1], [[1.0, 2.0, 3.0]])
    twin.update_rows("obj_omega", [1], [[1.0, 2.0, 3.0]])
    with pytest.deprecated_call(match="'obj_no_collide_until'"):
        pop.update_rows("obj_nocollide_until", [0], [99.0])
    twin.update_rows("obj_no_collide_until", [0], [99.0])
    for field in ("obj_bounding_radius", "obj_omega", "obj_no_collide_until"):
        np.testing.assert_array_equal(pop.numpy(field), twin.numpy(field))


def test_append_old_keywords_warn_and_give_the_same_arrays(device):
    new = _filled(device)
    columns = _columns()
    columns["w"], columns["radius"], columns["nocollide_until"] = (columns.pop(k) for k in
                                                                   ("omega", "bounding_radius", "no_collide_until"))
    old = Population(device, capacity=2)
    with pytest.deprecated_call(match=r"append\(w=\) is deprecated; use omega="):
        with pytest.deprecated_call(match=r"append\(radius=\) is deprecated; use bounding_radius="):
            with pytest.deprecated_call(match=r"append\(nocollide_until=\) is deprecated; use no_collide_until="):
                old.append(name="x", **columns)
    for group in ("model", "state", "scratch", "collision"):
        for field, values in getattr(new, group).numpy().items():
            np.testing.assert_array_equal(getattr(old, group).numpy()[field], values, err_msg=field)
    with pytest.raises(TypeError, match="both w="):
        Population(device).append(**_columns(w=OMEGA))


def test_update_rows_and_deactivate_rows_keyword(device):
    new, old = _filled(device), _filled(device)
    new.update_rows("obj_mass", ids=[1], values=[7.0])
    with pytest.deprecated_call(match=r"update_rows\(rows=\) is deprecated; use ids="):
        old.update_rows("obj_mass", rows=[1], values=[7.0])
    new.deactivate(ids=[0])
    with pytest.deprecated_call(match=r"deactivate\(rows=\) is deprecated; use ids="):
        old.deactivate(rows=[0])
    for field in ("obj_mass", "obj_active"):
        np.testing.assert_array_equal(old.numpy(field), new.numpy(field))
    np.testing.assert_array_equal(new.numpy("obj_active"), [0, 1])


def _orbiting(device):
    sim = aw.Simulation("ECI", aw.GravityModel.zonal(2), device=device, attitude=False)
    sim.add_many(aw.Body("s", 1.0, shape=aw.Sphere(0.2)), r=R, v=V)
    return sim


def test_advance_dense_dense_dt_keyword(device):
    new = _orbiting(device).advance_dense(120.0, collision_interval=30.0)
    with pytest.deprecated_call(match=r"advance_dense\(dense_dt=\) is deprecated; use collision_interval="):
        old = _orbiting(device).advance_dense(120.0, dense_dt=30.0)
    positional = _orbiting(device).advance_dense(120.0, 30.0)  # the second argument keeps its place
    np.testing.assert_array_equal(old[0], new[0])
    for a, b, c in zip(old[1:], new[1:], positional[1:]):
        assert a.numpy()[:2].tobytes() == b.numpy()[:2].tobytes() == c.numpy()[:2].tobytes()


def test_torque_free_and_attitude_old_keywords():
    q = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])
    inertia = np.array([1.0, 2.0, 3.0])
    new = tf.propagate(q=q, omega=OMEGA[0], inertia=inertia, dt=40.0)
    with pytest.deprecated_call(match=r"propagate\(q_body_to_frame=\) is deprecated; use q="):
        with pytest.deprecated_call(match=r"propagate\(omega_body=\) is deprecated; use omega="):
            old = tf.propagate(q_body_to_frame=q, omega_body=OMEGA[0], inertia=inertia, dt=40.0)
    for a, b in zip(old, new):
        np.testing.assert_array_equal(a, b)
    with pytest.deprecated_call(match=r"omega_period\(omega_body=\) is deprecated; use omega="):
        assert tf.omega_period(omega_body=OMEGA[0], inertia=inertia) == tf.omega_period(OMEGA[0], inertia)
    with pytest.deprecated_call(match=r"propagate_device\(omega_body=\) is deprecated; use omega="):
        with pytest.deprecated_call(match=r"propagate_device\(q_body_to_frame=\) is deprecated"):
            old = tf.propagate_device(q_body_to_frame=q, omega_body=OMEGA[0], inertia=inertia, dt=40.0, device="cpu")
    for a, b in zip(old, tf.propagate_device(q, OMEGA[0], inertia, 40.0, device="cpu")):
        np.testing.assert_array_equal(a, b)
    frame = np.array([0.0, 0.0, 7.29e-5])
    with pytest.deprecated_call(match=r"rate_relative\(omega_body=\) is deprecated; use omega="):
        np.testing.assert_array_equal(att.rate_relative(q, omega_body=OMEGA[0], omega_frame=frame),
                                      att.rate_relative(q, omega=OMEGA[0], omega_frame=frame))


@wp.func
def _old_minus_new(x: TermInput) -> Wrench:
    """Force and torque (TermInput.w - TermInput.omega) * 1e6: zero exactly when the two fields agree."""
    out = Wrench()
    d = (x.w - x.omega) * wp.float64(1.0e6)
    out.force = d
    out.torque = d
    return out


def test_term_input_w_is_omega():
    """A user term reading the deprecated field ``x.w`` sees what ``x.omega`` holds: a term returning their
    difference leaves the motion exactly as without any term."""
    runs = []
    for terms in ([aw.ForceTerm(_old_minus_new, name="w - omega")], []):
        sim = aw.Simulation("ECI", aw.GravityModel.zonal(2), device="cpu", rotation="coupled", terms=terms)
        sim.add_many(aw.Body("b", 2.0, shape=aw.Box(0.3, 0.2, 0.1)), r=R, v=V, omega=OMEGA)
        runs.append(sim.run(60.0, record_every=30.0))
    for name in ("position", "velocity", "acceleration", "euler_321", "angular_acceleration"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name), err_msg=name)
    assert "``w``" in TermInput.__doc__ and "deprecated" in TermInput.__doc__
