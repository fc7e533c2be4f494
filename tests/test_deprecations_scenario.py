"""Deprecated names of the scenario, events and separation layer (issue 12 item 1): each old spelling warns
(``pytest.deprecated_call``) and gives what the new one gives; giving both is an error. Removing the
aliases next release means deleting this file and the rows it exercises. No Warp launches."""

import argparse
import math

import numpy as np
import pytest

from avid_warp.cli import run as run_cli
from avid_warp.bodies import Body
from avid_warp.events import EventLayer
from avid_warp.scenario import (BodySpec, OutputSpec, PopulationSpec, ScenarioError, ScenarioKeyDeprecationWarning,
                                load_scenario, loads_scenario)
from avid_warp.events.separation import ChildPose, Impulse, RigidState, as_state, composite_body, separate
from avid_warp.shapes import Sphere

SCENARIO = """
duration = 60.0

[output]
record_every = 60.0
{output}

[[bodies]]
name = "sat"
mass = 10.0
shape = {{kind = "sphere", radius = 0.5}}
state = {{system = "KEPLER", a = 7.0e6, e = 0.001, i_deg = 51.6, raan = 0.1, argp = 0.2, nu = 0.3}}
{body}
"""

Q = "[0.0, 0.0, 0.38268343236508984, 0.9238795325112867]"


def scenario(body="", output=""):
    return SCENARIO.format(body=body, output=output)


def body_spec(body, **kwargs):
    return loads_scenario(scenario(body=body), **kwargs).bodies[0]


# ---------------------------------------------------------------------------------------------- TOML keys
@pytest.mark.parametrize("old, new, attr", [
    (f"quaternion = {Q}", f"q = {Q}", "q"),
    ("omega_body = [0.01, -0.02, 0.03]", "omega = [0.01, -0.02, 0.03]", "omega"),
    ("omega_body_deg = [1.0, 2.0, 3.0]", "omega_deg = [1.0, 2.0, 3.0]", "omega"),
])
def test_old_body_keys_warn_naming_the_key_and_give_the_same_spec(old, new, attr):
    with pytest.deprecated_call(match=r"<string>: bodies\[0\]\.(quaternion|omega_body(_deg)?) is deprecated; use "
                                      r"bodies\[0\]\.(q|omega(_deg)?)"):
        spec_old = body_spec(old)
    spec_new = body_spec(new)
    np.testing.assert_array_equal(getattr(spec_old, attr), getattr(spec_new, attr))
    np.testing.assert_array_equal(spec_old.q, spec_new.q)
    np.testing.assert_array_equal(spec_old.omega, spec_new.omega)


def test_the_warning_category_is_the_scenario_key_deprecation():
    with pytest.warns(ScenarioKeyDeprecationWarning) as record:
        body_spec(f"quaternion = {Q}\nomega_body = [0.0, 0.0, 0.1]")
    assert len(record) == 2 and all(issubclass(w.category, DeprecationWarning) for w in record)


@pytest.mark.parametrize("both, names", [
    (f"quaternion = {Q}\nq = {Q}", r"bodies\[0\]\.q or its deprecated old name bodies\[0\]\.quaternion"),
    ("omega_body = [0.0, 0.0, 0.1]\nomega = [0.0, 0.0, 0.1]", r"bodies\[0\]\.omega or .* bodies\[0\]\.omega_body"),
    ("omega_body_deg = [0.0, 0.0, 1.0]\nomega = [0.0, 0.0, 0.1]", r"bodies\[0\]\.omega or .*omega_body_deg"),
])
def test_old_and_new_body_key_together_is_an_error_naming_both(both, names):
    with pytest.raises(ScenarioError, match=names):
        body_spec(both)


def test_old_key_in_an_override_warns_too():
    with pytest.deprecated_call(match=r"bodies\[0\]\.quaternion is deprecated"):
        spec_old = body_spec("", overrides={"bodies[0].quaternion": [0.0, 0.0, 0.0, 1.0]})
    np.testing.assert_array_equal(spec_old.q, body_spec(f"q = {[0.0, 0.0, 0.0, 1.0]}").q)


def test_output_frame_is_output_system():
    with pytest.deprecated_call(match=r"output\.frame is deprecated; use output\.system"):
        old = loads_scenario(scenario(output='frame = "LLA"')).output
    new = loads_scenario(scenario(output='system = "LLA"')).output
    assert old == new and old.system == "LLA"
    with pytest.raises(ScenarioError, match=r"output\.system or its deprecated old name output\.frame"):
        loads_scenario(scenario(output='frame = "LLA"\nsystem = "LLA"'))
    # the top-level frame is the simulation frame: not renamed, no warning
    assert loads_scenario('frame = "ECI"\n' + scenario()).frame == "ECI"


POPULATION = """
[[populations]]
name = "pop"
mass = 1.0
shape = {kind = "sphere", radius = 0.1}
generator = {kind = "file", file = "pop.npz"}
"""


def population_from(tmp_path, **arrays):
    np.savez(tmp_path / "pop.npz", position=[[7.1e6, 0.0, 0.0], [0.0, 7.2e6, 0.0]],
             velocity=[[0.0, 7.5e3, 0.0], [-7.44e3, 0.0, 0.0]], **arrays)
    path = tmp_path / "s.toml"
    path.write_text(scenario() + POPULATION)
    return load_scenario(path).populations[0]


def test_old_npz_array_names_warn_and_give_the_same_population(tmp_path):
    h = math.sqrt(0.5)
    q, omega = np.array([[0.0, 0.0, h, h], [h, 0.0, 0.0, h]]), np.array([[0.1, 0.2, 0.3], [-0.1, 0.0, 0.05]])
    with pytest.deprecated_call(match=r"array '(quaternion|omega_body)' of populations\[0\]\.generator\.file \(pop\.npz\) is "
                                      r"deprecated; use '(q|omega)'"):
        old = population_from(tmp_path, quaternion=q, omega_body=omega)
    new = population_from(tmp_path, q=q, omega=omega)
    np.testing.assert_array_equal(old.q, new.q)
    np.testing.assert_array_equal(old.omega, new.omega)
    np.testing.assert_allclose(new.omega, omega, rtol=0, atol=0)
    with pytest.raises(ScenarioError, match=r"has both 'q' and its deprecated old name 'quaternion'"):
        population_from(tmp_path, q=q, quaternion=q)


def test_cli_prints_deprecated_keys_on_stderr(tmp_path, capsys):
    path = tmp_path / "old.toml"
    path.write_text(scenario(body=f"quaternion = {Q}", output='frame = "ECI"'))
    args = argparse.Namespace(scenario=str(path), overrides=[], device=None)
    spec = run_cli._load_showing_renamed_keys(load_scenario, args)
    err = capsys.readouterr().err
    assert f"avid-warp run: warning: {path}: bodies[0].quaternion is deprecated; use bodies[0].q" in err
    assert "output.frame is deprecated; use output.system" in err
    np.testing.assert_array_equal(spec.bodies[0].q, body_spec(f"q = {Q}").q)


# ---------------------------------------------------------------------------------------------- specs
def test_spec_attributes_and_keywords():
    spec = body_spec(f"q = {Q}\nomega = [0.0, 0.1, 0.0]")
    with pytest.deprecated_call(match=r"BodySpec\.quaternion is deprecated; use BodySpec\.q"):
        assert spec.quaternion is spec.q
    with pytest.deprecated_call(match=r"BodySpec\.omega_body is deprecated; use BodySpec\.omega"):
        assert spec.omega_body is spec.omega
    with pytest.deprecated_call(match=r"(quaternion|omega_body)=\) is deprecated"):
        old = BodySpec(spec.body, spec.r, spec.v, quaternion=spec.q, omega_body=spec.omega, system=spec.system)
    assert old.q is spec.q and old.omega is spec.omega
    with pytest.raises(TypeError, match="both quaternion="):
        BodySpec(spec.body, spec.r, spec.v, quaternion=spec.q, q=spec.q, omega=spec.omega, system="ECI")

    r, q, w = np.zeros((2, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)), np.ones((2, 3))
    pop = PopulationSpec("p", spec.body, "cloud", r, r, q, w)
    with pytest.deprecated_call(match=r"PopulationSpec\.quaternion"):
        assert pop.quaternion is q
    with pytest.deprecated_call(match=r"PopulationSpec\.omega_body"):
        assert pop.omega_body is w
    with pytest.deprecated_call(match=r"omega_body=\) is deprecated"):
        assert PopulationSpec("p", spec.body, "cloud", r, r, q=q, omega_body=w).omega is w

    out = OutputSpec("x.h5", 60.0, "LLA")
    with pytest.deprecated_call(match=r"OutputSpec\.frame is deprecated; use OutputSpec\.system"):
        assert out.frame == "LLA"
    with pytest.deprecated_call(match=r"frame=\) is deprecated"):
        assert OutputSpec("x.h5", 60.0, frame="LLA") == out


# ---------------------------------------------------------------------------------------------- separation
def missile():
    parts = [ChildPose(Body("a", 900.0, Sphere(1.0)), [0.0, 0.0, -1.0]),
             ChildPose(Body("b", 300.0, Sphere(0.5)), [0.0, 0.0, 2.0])]
    return composite_body("m", parts)


STATE = dict(r=[7.0e6, 1.0e3, -2.0e3], v=[10.0, 7.5e3, 1.2e3], q=[0.1, -0.2, 0.3, 0.9273618495495703],
             omega=[0.05, -0.12, 0.4])


def test_rigid_state_w_is_omega():
    new = RigidState(**STATE)
    old_kw = dict(STATE)
    old_kw["w"] = old_kw.pop("omega")
    with pytest.deprecated_call(match=r"RigidState\.__init__\(w=\) is deprecated; use omega="):
        old = RigidState(**old_kw)
    np.testing.assert_array_equal(old.omega, new.omega)
    with pytest.deprecated_call(match=r"RigidState\.w is deprecated; use RigidState\.omega"):
        np.testing.assert_array_equal(new.w, new.omega)
    with pytest.deprecated_call(match=r"state key 'w' is deprecated; use 'omega'"):
        from_dict = as_state(old_kw, "state")
    np.testing.assert_array_equal(from_dict.omega, new.omega)
    with pytest.raises(ValueError, match="both 'w'"):
        as_state({**STATE, "w": STATE["omega"]}, "state")
    # omega is the body-axes rate; the frame-axes one (the old property omega) is omega_frame
    from avid_warp.attitude import quat_to_matrix

    np.testing.assert_allclose(new.omega_frame, quat_to_matrix(new.q) @ new.omega, rtol=0, atol=0)


def test_separate_group_id_and_spawn_set_aliases():
    parent, children = missile()
    impulses = [Impulse(0, 1, [0.1, 0.0, 0.5], [0.0, 3.0, 10.0])]
    new = separate(parent, RigidState(**STATE), children, impulses=impulses, group=7)
    with pytest.deprecated_call(match=r"separate\(group_id=\) is deprecated; use group="):
        old = separate(parent, RigidState(**STATE), children, impulses=impulses, group_id=7)
    for name in ("mass", "r", "v", "q", "omega", "inertia", "bounding_radius", "group"):
        np.testing.assert_array_equal(getattr(old, name), getattr(new, name), err_msg=name)
    assert np.all(new.group == 7)
    with pytest.raises(TypeError, match="both group_id="):
        separate(parent, RigidState(**STATE), children, group=1, group_id=1)
    with pytest.deprecated_call(match=r"SpawnSet\.w is deprecated; use Separation\.omega"):
        assert new.w is new.omega
    with pytest.deprecated_call(match=r"SpawnSet\.group_id is deprecated; use Separation\.group"):
        assert new.group_id is new.group
    cols = new.population_columns()
    assert "w" not in set(cols) and "radius" not in set(cols)
    with pytest.deprecated_call(match="key 'w' is deprecated; use 'omega'"):
        assert cols["w"] is new.omega
    with pytest.deprecated_call(match="key 'radius' is deprecated; use 'bounding_radius'"):
        assert cols["radius"] is new.bounding_radius


# ---------------------------------------------------------------------------------------------- events
SPAWN = dict(r=np.array([[7.2e6, 0.0, 0.0]]), v=np.array([[0.0, 7.44e3, 0.0]]), q=(0, 0, 0, 1), mass=2.0,
             inertia=(1, 1, 1), shape_id=0, shape_params=(0.2, 0, 0), name="new", group=3)


@pytest.mark.parametrize("old, new, value", [
    ("w", "omega", (0.0, 0.1, 0.0)),
    ("radius", "bounding_radius", 0.2),
    ("nocollide_until", "no_collide_until", 20.0),
])
def test_old_spawn_params_warn_and_are_stored_under_the_new_names(old, new, value):
    base = {"omega": (0.0, 0.0, 0.0), "bounding_radius": 0.2}
    layer_new, layer_old = EventLayer(), EventLayer()
    layer_new.schedule(10.0, "spawn", [0], **SPAWN, **{**base, new: value})
    params = {k: v for k, v in {**base, old: value}.items() if k != new}
    with pytest.deprecated_call(match=f"spawn event parameter '{old}' is deprecated; use '{new}'"):
        layer_old.schedule(10.0, "spawn", [0], **SPAWN, **params)
    (a,), (b,) = layer_new.pending(), layer_old.pending()
    assert set(a.params) == set(b.params) and old not in b.params
    for key in a.params:
        np.testing.assert_array_equal(np.asarray(a.params[key]), np.asarray(b.params[key]), err_msg=key)
    with pytest.raises(ValueError, match=f"both '{old}' \\(deprecated\\) and '{new}'"):
        EventLayer().schedule(10.0, "spawn", [0], **SPAWN, **{**base, new: value, old: value})


def test_old_spawn_params_of_a_failure_event_warn_once():
    old_layer, new_layer = EventLayer(seed=1), EventLayer(seed=1)
    with pytest.warns(DeprecationWarning) as record:
        old_layer.schedule_failure("spawn", [0], probability=1.0, t_min=5.0, t_max=6.0,
                                   **SPAWN, w=(0.0, 0.0, 0.0), radius=0.2)
    assert len(record) == 2  # one warning per old name, not one per check
    new_layer.schedule_failure("spawn", [0], probability=1.0, t_min=5.0, t_max=6.0,
                               **SPAWN, omega=(0.0, 0.0, 0.0), bounding_radius=0.2)
    (a,), (b,) = new_layer.pending(), old_layer.pending()
    assert a.time == b.time and set(a.params) == set(b.params)
