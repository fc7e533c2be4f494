"""Events are checked when scheduled (types, kinds, parameters, finite times) and against the simulation
before a run opens any output (ids, the clock, fragment counts): errors name the event and the field."""

import numpy as np
import pytest

from avid_warp import Body, Cylinder, GravityModel, Simulation, Sphere
from avid_warp.events import EventLayer, Outcome
from avid_warp.events.separation import ChildPose, Impulse

from helpers import MU, elements_to_state

BALL = Body("ball", 10.0, shape=Sphere(0.5))
STAGE = Body("stage", 1000.0, shape=Cylinder(1.2, 6.0))


class Sink:
    """Records whether a run opened it (a refused run must not)."""

    def __init__(self):
        self.opened = False

    def open(self, sim, meta):
        self.opened = True

    def write(self, t, sample):
        pass

    def close(self, complete):
        pass


def two_body_sim(events, body=BALL):
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device="cpu", attitude=False, events=events)
    for k in range(2):
        r, v = elements_to_state(7000e3 + 300e3 * k, 0.01, 0.4, 0.2 * k, 0.0, 0.3 * k)
        sim.add(Body(f"{body.name}{k}", body.mass, shape=body.shape), r=r, v=v)
    return sim


def refused_before_output(sim, match, duration=100.0):
    sink = Sink()
    with pytest.raises(ValueError, match=match):
        sim.run(duration, sinks=[sink])
    assert not sink.opened


def test_ids_out_of_range_are_refused_before_the_run_opens_output():
    events = EventLayer()
    events.schedule(50.0, "removal", [0])
    events.schedule(60.0, "mass_change", [5], mass=3.0)  # used to be an IndexError mid-run
    sim = two_body_sim(events)
    refused_before_output(sim, r"event 1 \(mass_change at t = 60 s, #1 in the schedule\): ids\[0\] = 5 must be an "
                               r"object index in \[0, 2\)")
    assert sim.t == 0.0 and not sim.events.applied


def test_ids_of_objects_an_earlier_event_adds_are_left_to_that_event():
    events = EventLayer()
    spawn = dict(r=np.array([[7.2e6, 0.0, 0.0]]), v=np.array([[0.0, 7.44e3, 0.0]]), q=(0, 0, 0, 1), omega=(0, 0, 0),
                 mass=2.0, inertia=(1, 1, 1), shape_id=0, shape_params=(0.2, 0, 0), bounding_radius=0.2, name="new")
    events.schedule(10.0, "spawn", [0], **spawn)
    events.schedule(20.0, "mass_change", [2], mass=1.5)  # object 2 exists from t = 10 s
    events.schedule(30.0, "removal", [7])  # never exists
    sim = two_body_sim(events)
    events.validate(sim)
    with pytest.raises(ValueError, match=r"event 2 \(removal at t = 30 s\): ids\[0\] = 7 must be an object index "
                                         r"in \[0, 3\) when it is applied"):
        sim.run(40.0)
    assert sim.population.numpy("obj_mass")[2] == 1.5


def test_mass_change_needs_a_positive_mass():
    events = EventLayer()
    with pytest.raises(ValueError, match=r"event 0 \(mass_change at t = 5 s\): parameter\(s\) \['mass'\] required"):
        events.schedule(5.0, "mass_change", [0])  # used to be a KeyError when applied
    for bad in (0.0, -2.0):
        with pytest.raises(ValueError, match="mass must be > 0 kg"):
            events.schedule(5.0, "mass_change", [0], mass=bad)
    with pytest.raises(ValueError, match="mass .*must be finite"):
        events.schedule(5.0, "mass_change", [0], mass=float("nan"))
    with pytest.raises(ValueError, match=r"one value or one per id \(2\)"):
        events.schedule(5.0, "mass_change", [0, 1], mass=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['mas'\]; accepted: \['inertia', 'mass'\]"):
        events.schedule(5.0, "mass_change", [0], mas=2.0)
    with pytest.raises(ValueError, match="inertia must have shape"):
        events.schedule(5.0, "mass_change", [0], mass=2.0, inertia=[1.0, 2.0])
    assert events.pending() == []
    events.schedule(5.0, "mass_change", [0, 1], mass=[1.0, 2.0], inertia=(1.0, 1.0, 1.0))
    assert len(events.pending()) == 1


def test_handlers_must_be_callable_and_return_an_outcome():
    events = EventLayer()
    with pytest.raises(TypeError, match="handler for event kind 'burn' must be callable"):
        events.register("burn", "not a function")
    with pytest.raises(TypeError, match="event kind must be a non-empty string"):
        events.register(3, lambda sim, event, rng: None)
    events.register("burn", lambda sim, event, rng: None)
    events.schedule(5.0, "burn", [0])
    sim = two_body_sim(events)
    with pytest.raises(TypeError, match="handler of event kind 'burn' must return an Outcome, got NoneType"):
        sim.run(10.0)
    ok = EventLayer()
    ok.register("noop", lambda sim, event, rng: Outcome(np.zeros(0, np.int64), np.zeros(0, np.int64)))
    ok.schedule(5.0, "noop", [1], anything="goes")  # registered kinds keep their own parameters
    two_body_sim(ok).run(10.0)
    assert [e.kind for e, _ in ok.applied] == ["noop"]


def test_unknown_kinds_bad_times_and_bad_ids_are_refused_when_scheduled():
    events = EventLayer()
    with pytest.raises(ValueError, match=r"event kind must be one of \[.*'removal'.*\] \(more with register\), "
                                         r"got 'teleport'"):
        events.schedule(1.0, "teleport", [0])
    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ValueError, match="time must be finite"):
            events.schedule(bad, "removal", [0])
    for bad in ("10", None, True):
        with pytest.raises(TypeError, match="time must be a number"):
            events.schedule(bad, "removal", [0])
    with pytest.raises(TypeError, match=r"ids\[1\] must be an integer object index, got 1.5"):
        events.schedule(1.0, "removal", [0, 1.5])  # used to be truncated to 1 silently
    with pytest.raises(TypeError, match=r"ids\[0\] must be an integer"):
        events.schedule(1.0, "removal", [True])
    with pytest.raises(ValueError, match=r"ids\[0\] must be an object index >= 0, got -1"):
        events.schedule(1.0, "removal", [-1])
    with pytest.raises(ValueError, match=r"a removal acts on at least 1 object"):
        events.schedule(1.0, "removal", [])
    with pytest.raises(ValueError, match=r"an? explosion acts on exactly 1 object\(s\), got ids \[0, 1\]"):
        events.schedule(1.0, "explosion", [0, 1])
    with pytest.raises(ValueError, match="two different objects"):
        events.schedule(1.0, "collision_breakup", [3, 3])
    with pytest.raises(ValueError, match=r"takes no|unknown parameter\(s\) \['mass'\]"):
        events.schedule(1.0, "removal", [0], mass=2.0)
    assert events.pending() == []


def test_an_event_before_the_clock_is_refused_instead_of_never_firing():
    events = EventLayer()
    sim = two_body_sim(events)
    sim.run(100.0)
    events.schedule(50.0, "removal", [1])  # the clock is at 100 s: it would never fire
    refused_before_output(sim, r"event 0 \(removal at t = 50 s, #0 in the schedule\): time must be >= the "
                               r"simulation's clock t = 100 s")
    events.validate(sim, duration=-100.0)  # a backward run reaches it


def test_explosion_kind_keyword_is_the_explosions_object_class():
    events = EventLayer(seed=1)
    events.schedule(10.0, "explosion", [0], kind="rocket_body", lc_min=0.3)  # "multiple values for 'kind'" before
    assert events.pending()[0].kind == "explosion" and events.pending()[0].params == {"kind": "rocket_body",
                                                                                      "lc_min": 0.3}
    sim = two_body_sim(events, body=STAGE)
    sim.run(20.0)
    (event, outcome), = events.applied
    assert event.kind == "explosion" and outcome.spawned.size > 10
    with pytest.raises(ValueError, match=r"event 1 \(explosion at t = 10 s\): kind must be one of "
                                         r"\('spacecraft', 'rocket_body'\), got 'rocketbody'"):
        events.schedule(10.0, "explosion", [0], kind="rocketbody")
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['lcmin'\]"):
        events.schedule(10.0, "explosion", [0], lcmin=0.1)
    with pytest.raises(ValueError, match="lc_min must be > 0"):
        events.schedule(10.0, "explosion", [0], lc_min=-1.0)
    with pytest.raises(ValueError, match="event 1 .*max_fragments must be an integer >= 1"):
        events.schedule(10.0, "explosion", [0], max_fragments=0)


def test_an_explosion_too_fine_for_its_fragment_bound_is_refused_before_the_run():
    events = EventLayer()
    events.schedule(10.0, "explosion", [1], lc_min=1e-4)  # 6 x 1e-4^-1.6 = 1.5e7 fragments
    sim = two_body_sim(events, body=STAGE)
    refused_before_output(sim, r"event 0 \(explosion at t = 10 s, #0 in the schedule\): the explosion of 'stage1' "
                               r"with lc_min = 0.0001 m would make about 1.5\d*e\+07 fragments, more than "
                               r"max_fragments = 1,000,000")


def test_exploding_a_removed_object_is_refused():
    events = EventLayer()
    sim = two_body_sim(events, body=STAGE)
    sim.population.deactivate([0])
    events.schedule(10.0, "explosion", [0], lc_min=0.5)
    refused_before_output(sim, r"ids\[0\] = 0 \('stage0'\) was removed at an earlier event")


def test_failure_events_are_checked_whether_or_not_they_happen():
    events = EventLayer()
    with pytest.raises(ValueError, match=r"parameter\(s\) \['mass'\] required"):
        events.schedule_failure("mass_change", [0], probability=0.0, t_min=1.0, t_max=2.0)
    with pytest.raises(ValueError, match="probability must be in"):
        events.schedule_failure("removal", [0], probability=float("nan"), t_min=1.0, t_max=2.0)
    with pytest.raises(ValueError, match="draw_id"):
        events.schedule_failure("removal", [0], probability=0.5, t_min=1.0, t_max=2.0, draw_id=-1)
    with pytest.raises(TypeError, match="t_min must be a number"):
        events.schedule_failure("removal", [0], probability=0.5, t_min="1", t_max=2.0)
    assert events.schedule_failure("explosion", [0], probability=1.0, t_min=1.0, t_max=2.0, kind="rocket_body") == 0


def test_separation_parameters_are_checked_when_scheduled():
    events = EventLayer()
    half = Body("half", 5.0, shape=Sphere(0.4))
    children = [ChildPose(half, [0.0, 0.0, 0.5]), ChildPose(half, [0.0, 0.0, -0.5])]
    with pytest.raises(ValueError, match=r"parameter\(s\) \['children'\] required"):
        events.schedule(1.0, "separation", [0])
    with pytest.raises(TypeError, match=r"event 0 \(separation at t = 1 s\): children\[1\] must be a ChildPose"):
        events.schedule(1.0, "separation", [0], children=[children[0], half])
    with pytest.raises(ValueError, match=r"impulses\[0\] child indices must be < 2, got \(0, 2\)"):
        events.schedule(1.0, "separation", [0], children=children, impulses=[Impulse(0, 2, [0, 0, 0], [0, 0, 1])])
    with pytest.raises(ValueError, match="unknown parameter"):
        events.schedule(1.0, "separation", [0], children=children, names=["a", "b"])
    events.schedule(1.0, "separation", [0], children=children, impulses=[Impulse(0, 1, [0, 0, 0], [0, 0, 1.0])])
    assert len(events.pending()) == 1


def test_reentry_altitude_is_a_number_named_in_the_message():
    for bad in ("x", True, [100e3]):
        with pytest.raises(TypeError, match="reentry_altitude must be a number"):
            EventLayer(reentry_altitude=bad)
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="reentry_altitude must be >= 0 m"):
            EventLayer(reentry_altitude=bad)
    assert EventLayer(reentry_altitude=100000).reentry_altitude == 100e3


def test_fragment_names_that_are_taken_are_refused_before_the_run():
    """An explosion names its fragments <parent>_frag_<k>, a collision break-up ev<id>_frag_<k>: a user
    object already called so is refused before any output (it would stop the run at the break-up)."""
    from avid_warp.collision.step import Cascade
    from avid_warp.collision.screen import CollisionConfig

    events = EventLayer()
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device="cpu", attitude=False, events=events)
    r, v = elements_to_state(7.0e6, 0.001, 0.5, 0.0, 0.0, 0.0)
    sim.add(Body("sat", 100.0, shape=Sphere(1.0)), r=r, v=v)
    r2, v2 = elements_to_state(7.0e6, 0.001, 0.5, 0.0, 0.0, 1.0)
    sim.add(Body("sat_frag_3", 1.0, shape=Sphere(0.1)), r=r2, v=v2)
    events.schedule(10.0, "explosion", [0])
    with pytest.raises(ValueError, match=r"fragments are named sat_frag_<k>, but 'sat_frag_3' is already"):
        sim.run(60.0)
    sim2 = Simulation("ECI", GravityModel.zonal(2), device="cpu", attitude=False,
                      collisions=CollisionConfig(interval=10.0), cascade=Cascade())
    sim2.add(Body("ev7_frag_0", 1.0, shape=Sphere(0.1)), r=r2, v=v2)
    with pytest.raises(ValueError, match=r"'ev7_frag_0' is the form collision break-up fragments are named"):
        sim2.run(60.0)
