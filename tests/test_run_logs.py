"""Everything that happened is in the run file: conjunction rows, the event log, fragment lineage and
object ends, written whole (crash-safe) and returned by read_run exactly as the simulation logged them;
the explosion's ``kind=`` keyword reaches the break-up model."""

import json
import os
import signal

import h5py
import numpy as np
import pytest

from avid_warp import Body, Box, GravityModel, Simulation, Sphere
from avid_warp.cli.run import log_counts
from avid_warp.collision.conjunctions import CONJUNCTION_FIELDS, conjunction_rows
from avid_warp.collision.screen import CollisionConfig, screen
from avid_warp.events import EventLayer
from avid_warp.events.breakup import breakup_explosion
from avid_warp.events.separation import RigidState
from avid_warp.io.logs import END_FIELDS, EVENT_FIELDS, params_json
from avid_warp.io.recorder import Recorder, read_run

from helpers import MU, elements_to_state, signal_after_rows

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STAGE = Body("stage", 900.0, shape=Box(3.0, 2.0, 2.0))
BALL = Body("ball", 10.0, shape=Sphere(0.5))
R0, T0, D, INC = 7000e3, 300.0, 150.0, np.radians(40.0)


def crossing_pair():
    """a: circular equatorial orbit of radius R0; b: circular, inclination INC, radius R0 + D; both on the
    x axis at T0 (closed form of the encounter: tca T0, miss D, r_rtn (D, 0, 0))."""
    out = []
    for radius, inc in ((R0, 0.0), (R0 + D, INC)):
        u = -np.sqrt(MU / radius**3) * T0
        out.append((radius * np.array([np.cos(u), np.sin(u) * np.cos(inc), np.sin(u) * np.sin(inc)]),
                    np.sqrt(MU / radius) * np.array([-np.sin(u), np.cos(u) * np.cos(inc), np.cos(u) * np.sin(inc)])))
    return out


def as_logged(applied):
    """The sim's applied events as the event log's columns (params through JSON, as the file keeps them)."""
    return {"time": [e.time for e, _ in applied], "kind": [e.kind for e, _ in applied],
            "event": [e.seq for e, _ in applied], "ids": [list(e.ids) for e, _ in applied],
            "params": [json.loads(params_json(e.params)) for e, _ in applied],
            "removed": [o.removed.tolist() for _, o in applied], "spawned": [o.spawned.tolist() for _, o in applied]}


def test_explosion_and_conjunction_screening_are_in_the_file_as_the_sim_logged_them(tmp_path):
    events = EventLayer(seed=3)
    events.schedule(100.0, "explosion", [2], kind="rocket_body", lc_min=0.5)
    config = CollisionConfig(interval=10.0, margin=0.0, mode="conjunction", conjunction_threshold=1e3)
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device="cpu", events=events, collisions=config)
    for k, (r, v) in enumerate(crossing_pair()):
        sim.add(Body(f"ball{k}", 10.0, shape=Sphere(0.5)), r=r, v=v)
    r_s, v_s = elements_to_state(7600e3, 0.01, 1.2, 0.5, 0.3, 2.0)
    sim.add(STAGE, r=r_s, v=v_s)
    path = tmp_path / "run.h5"
    rec = Recorder(path)
    sim.run(600.0, record_every=100.0, sinks=[rec])
    run = read_run(path)

    # the event log: one explosion, with its parameters, the parent removed and the fragments it added
    (event, outcome), = sim.events.applied
    logged = as_logged(sim.events.applied)
    got = run["events"]
    assert set(got) == set(EVENT_FIELDS)
    assert got["time"].tolist() == logged["time"] == [100.0] and got["kind"] == ["explosion"]
    assert got["event"].tolist() == logged["event"] and [x.tolist() for x in got["ids"]] == [[2]]
    assert got["params"] == logged["params"] == [{"kind": "rocket_body", "lc_min": 0.5}]
    assert [x.tolist() for x in got["removed"]] == [[2]]
    assert [x.tolist() for x in got["spawned"]] == logged["spawned"] == [list(range(3, sim.population.obj_count))]
    assert outcome.spawned.size > 5

    # lineage of every object: the fragments are children of the stage, born at the explosion
    lin = sim.lineage.arrays()
    for name in ("parent", "generation", "birth_event", "birth_time"):
        np.testing.assert_array_equal(run[name], lin[name], err_msg=name)
    assert run["parent"].tolist() == [-1, -1, -1] + [2] * outcome.spawned.size
    assert run["generation"].tolist() == [0, 0, 0] + [1] * outcome.spawned.size
    assert np.all(run["birth_event"][3:] == event.seq) and np.all(run["birth_time"][3:] == 100.0)
    assert np.all(run["birth_time"][:3] == 0.0) and np.all(run["birth_event"][:3] == -1)

    # object ends: the stage, removed by its explosion
    ends = sim.ends
    assert set(run["ends"]) == set(END_FIELDS)
    np.testing.assert_array_equal(run["ends"]["id"], ends["id"])
    np.testing.assert_array_equal(run["ends"]["time"], ends["time"])
    assert run["ends"]["reason"] == list(ends["reason"]) == ["explosion"] and ends["id"].tolist() == [2]

    # conjunction rows: exactly those the stepper made, and the pair's matches the closed form
    table = sim.conjunction_rows  # the public view of what the stepper made
    conj = run["conjunctions"]
    assert set(conj) == set(CONJUNCTION_FIELDS) and conj["time"].size == table.size
    for name in CONJUNCTION_FIELDS:
        np.testing.assert_array_equal(conj[name], table[name], err_msg=name)
    pair = np.flatnonzero((conj["id_a"] == 0) & (conj["id_b"] == 1))
    assert pair.size == 1
    k = pair[0]
    va, vb = np.sqrt(MU / R0), np.sqrt(MU / (R0 + D))
    assert abs(conj["time"][k] - T0) < 1e-3 and abs(conj["miss"][k] - D) < 1e-2
    np.testing.assert_allclose(conj["r_rtn"][k], [D, 0.0, 0.0], atol=0.05)
    np.testing.assert_allclose(conj["v_rtn"][k], [0.0, vb * np.cos(INC) - va, vb * np.sin(INC)], atol=1e-3)
    assert run.meta["conjunction_units"]["r_rtn"] == "m" and run.meta["event_units"]["time"] == "s"
    assert run.meta["end_units"]["time"] == "s"

    # the counts avid-warp run prints are the file's
    counts = log_counts(sim)
    assert counts == {"conjunctions": conj["time"].size, "events": 1, "fragments": outcome.spawned.size, "ends": 1}
    assert rec.counts["events"] == 1 and rec.counts["conjunctions"] == conj["time"].size


def test_lineage_of_a_two_generation_cascade(tmp_path):
    events = EventLayer(seed=5)
    events.schedule(50.0, "explosion", [0], lc_min=0.1)                 # sat -> fragments 2 ..
    events.schedule(100.0, "explosion", [2], lc_min=0.05)               # a fragment of sat -> its fragments
    events.schedule(150.0, "collision_breakup", [3, 1], lc_min=0.1)     # a fragment of sat hits "other"
    sim = Simulation("ECI", GravityModel.zonal(2), device="cpu", events=events)
    r, v = elements_to_state(7000e3, 0.001, 0.9, 0.2, 0.1, 0.3)
    sim.add(Body("sat", 800.0, shape=Box(2.0, 1.5, 1.0)), r=r, v=v, omega=[0.01, 0.02, -0.01])
    r2, v2 = elements_to_state(7300e3, 0.001, 0.5, 0.2, 0.1, 0.3)
    sim.add(Body("other", 300.0, shape=Box(1.0, 1.0, 1.0)), r=r2, v=v2)
    path = tmp_path / "cascade.h5"
    sim.run(200.0, record_every=50.0, sinks=[Recorder(path, compression="gzip")])  # logs copied at close
    run = read_run(path)
    mass = sim.population.numpy("obj_mass")
    (e0, o0), (e1, o1), (e2, o2) = sim.events.applied
    parent, gen = run["parent"], run["generation"]
    # roots
    assert parent[:2].tolist() == [-1, -1] and gen[:2].tolist() == [0, 0]
    # first generation: sat's fragments, born at 50 s of event 0
    first = o0.spawned
    assert np.all(parent[first] == 0) and np.all(gen[first] == 1)
    assert np.all(run["birth_event"][first] == e0.seq) and np.all(run["birth_time"][first] == 50.0)
    # second generation: the fragments of fragment 2, born at 100 s
    second = o1.spawned
    assert second.size > 10 and np.all(parent[second] == 2) and np.all(gen[second] == 2)
    assert np.all(run["birth_event"][second] == e1.seq) and np.all(run["birth_time"][second] == 100.0)
    # a collision break-up: each fragment is the child of the object it came from (mass kept per parent),
    # so "other" (a root) has generation-1 children and fragment 3 generation-2 ones
    third = o2.spawned
    for p, g in ((3, 2), (1, 1)):
        mine = third[parent[third] == p]
        assert mine.size >= 1 and np.all(gen[mine] == g)
        assert np.isclose(mass[mine].sum(), run["mass"][p], rtol=1e-12)
    assert set(parent[third].tolist()) == {1, 3}
    # the ancestry walks back to a root in `generation` steps
    for i in (int(second[0]), int(third[0]), int(third[-1])):
        steps, j = 0, i
        while parent[j] >= 0:
            j, steps = parent[j], steps + 1
        assert steps == gen[i] and gen[j] == 0
    # the object ends: the three parents, at their events
    assert run["ends"]["id"].tolist() == [0, 2, 1, 3] and run["ends"]["time"].tolist() == [50.0, 100.0, 150.0, 150.0]
    assert run["ends"]["reason"] == ["explosion", "explosion", "collision_breakup", "collision_breakup"]
    assert run["events"]["kind"] == ["explosion", "explosion", "collision_breakup"]


def test_the_explosion_kind_keyword_chooses_the_breakup_model():
    """schedule(t, "explosion", ids, kind=...) passes kind to the NASA model (it once collided with the
    event kind): the fragments are those of breakup_explosion(kind=...) of the parent at the event."""
    r, v = elements_to_state(7200e3, 0.01, 0.7, 0.1, 0.2, 0.3)
    masses = {}
    for kind in ("rocket_body", "spacecraft"):
        events = EventLayer(seed=11)
        events.schedule(0.0, "explosion", [0], kind=kind, lc_min=0.2)
        sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device="cpu", events=events)
        sim.add(STAGE, r=r, v=v)
        sim.run(1.0)
        ref = breakup_explosion(STAGE, RigidState(r, v, np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3)), seed=11,
                                event_id=0, kind=kind, lc_min=0.2)
        pop = sim.population
        assert pop.obj_count - 1 == len(ref) and sim.events.applied[0][0].params["kind"] == kind
        np.testing.assert_array_equal(pop.numpy("obj_mass")[1:], ref.mass)
        np.testing.assert_array_equal(pop.numpy("obj_shape_params")[1:], ref.shape_params)
        masses[kind] = pop.numpy("obj_mass")[1:]
    a, b = masses["rocket_body"], masses["spacecraft"]
    assert a.size != b.size or not np.array_equal(a, b)  # the two models give other fragments


def test_conjunction_rows_pushed_to_a_recorder_read_back_bit_for_bit(tmp_path):
    """log_conjunctions takes conjunction_rows output (a structured array or its columns) and refuses bad rows."""
    (ra, va), (rb, vb) = crossing_pair()
    sim = Simulation("ECI", GravityModel.point_mass(mu=MU), device="cpu")
    sim.add(BALL, r=ra, v=va)
    t_nodes = np.arange(0.0, 2 * T0 + 10.0, 20.0)
    from avid_warp.dynamics.kepler import propagate

    dense = np.zeros((3, 2, t_nodes.size, 3))
    for j, t in enumerate(t_nodes):
        dense[0, :, j], dense[1, :, j] = propagate(np.array([ra, rb]), np.array([va, vb]), np.full(2, t), mu=MU)
    dense[2] = -MU * dense[0] / np.linalg.norm(dense[0], axis=2, keepdims=True) ** 3
    config = CollisionConfig(interval=20.0, margin=0.0, mode="conjunction", conjunction_threshold=5e3)
    records = screen(t_nodes, *dense, np.full(2, 0.5), np.ones(2, dtype=np.int32), 2, config=config, device="cpu")
    rows = conjunction_rows(records[records["local_min"]], t_nodes, *dense)
    rec = Recorder(tmp_path / "c.h5")

    class Pusher:
        def open(self, sim, meta):
            pass

        def write(self, t, sample):
            if t == 100.0:
                rec.log_conjunctions(rows)
                rec.log_conjunctions({name: rows[name] for name in CONJUNCTION_FIELDS})

        def close(self, complete):
            pass

    sim.run(200.0, record_every=100.0, sinks=[rec, Pusher()])
    conj = read_run(tmp_path / "c.h5")["conjunctions"]
    both = np.concatenate([rows, rows])
    for name in CONJUNCTION_FIELDS:
        np.testing.assert_array_equal(conj[name], both[name], err_msg=name)
    bad = Recorder(tmp_path / "bad.h5")
    bad.open(sim, {})
    try:
        with pytest.raises(ValueError, match=r"missing the conjunction field\(s\) \['id_a'"):
            bad.log_conjunctions({"time": [0.0]})
        cols = {name: rows[name] for name in CONJUNCTION_FIELDS}
        with pytest.raises(ValueError, match=r"records\['miss'\] must be finite"):
            bad.log_conjunctions(dict(cols, miss=np.full(rows.size, np.nan)))
        with pytest.raises(ValueError, match=r"records\['r_rtn'\] must have shape"):
            bad.log_conjunctions(dict(cols, r_rtn=np.zeros((rows.size, 2))))
    finally:
        bad.close(False)


KILLED = r'''
import sys, time
sys.path.insert(0, {tests!r})
sys.path.insert(0, {root!r})
import numpy as np
from avid_warp import Body, Sphere, GravityModel, Simulation
from avid_warp.events import EventLayer
from avid_warp.io.recorder import Recorder
from helpers import elements_to_state

class Slow:
    def open(self, sim, meta): pass
    def write(self, t, sample):
        print(f"row {{t}}", flush=True)
        time.sleep(0.03)
    def close(self, complete): pass

events = EventLayer()
for k in range(1, 3990):  # three mass changes per output interval, with long JSON parameters
    events.schedule(20.0 * k, "mass_change", [k % 2], mass=[1.0 + k])
sim = Simulation("ECI", GravityModel.point_mass(), device="cpu", events=events)
for i in range(2):
    r, v = elements_to_state(7.0e6 + 1e5 * i, 0.001, 0.3 * i, 0.1, 0.2, 0.5 * i)
    sim.add(Body(f"b{{i}}", 10.0, shape=Sphere(0.5)), r=r, v=v)
sim.run(3990 * 20.0, record_every=60.0, sinks=[Recorder({path!r}), Slow()], store=False)
'''


def test_a_killed_run_keeps_whole_event_rows_up_to_its_last_row(tmp_path):
    path = str(tmp_path / "killed.h5")
    code = KILLED.format(tests=os.path.join(ROOT, "tests"), root=ROOT, path=path)
    signal_after_rows(code, 15, signal.SIGKILL, root=ROOT)
    run = read_run(path)
    until = run.meta["complete_until"]
    got = run["events"]
    n = got["time"].size
    with h5py.File(path, "r") as f:
        g = f["events"]
        assert g.attrs["count"] == n
        assert all(g[k if k not in ("ids", "removed", "spawned") else k + "_end"].shape[0] >= n for k in EVENT_FIELDS)
    # whole rows, in order, as scheduled; every event up to the last complete row is there
    k = np.arange(1, n + 1)
    np.testing.assert_array_equal(got["time"], 20.0 * k)
    assert got["kind"] == ["mass_change"] * n and [x.tolist() for x in got["ids"]] == [[int(i) % 2] for i in k]
    assert got["params"] == [{"mass": [1.0 + i]} for i in k]
    assert n >= int(until // 20.0) and until >= 14 * 60.0


def test_avid_warp_run_prints_the_counts_the_file_holds(tmp_path, capsys):
    from avid_warp.cli.run import EXIT_OK, main

    out = tmp_path / "df.h5"
    scenario = os.path.join(ROOT, "assets", "scenarios", "debris_field.toml")
    assert main([scenario, "--out", str(out), "-o", "collisions.enabled=true", "-o", "populations[0].count=300",
                 "-o", "duration=960"]) == EXIT_OK
    text = capsys.readouterr().out
    run = read_run(out)
    n_conj = run["conjunctions"]["time"].size
    assert n_conj > 0 and f"conjunctions   {n_conj}\n" in text
    assert "events         0 (0 objects born in them)" in text and "object ends    0" in text
    assert np.all(run["conjunctions"]["miss"] < 1000.0)  # the scenario's conjunction threshold [m]
    np.testing.assert_allclose(np.linalg.norm(run["conjunctions"]["r_rtn"], axis=1), run["conjunctions"]["miss"],
                               rtol=1e-12)


def test_rows_past_a_groups_count_are_not_read(tmp_path):
    """What a process killed inside an append leaves (datasets grown and written, count not yet raised)
    is not returned: only whole rows below count."""
    from avid_warp.events import Event, Outcome
    from avid_warp.io import logs

    applied = [(Event(float(k), (k, k + 1), k, "removal", {"note": [k]}),
                Outcome(removed=np.arange(k % 3), spawned=np.zeros(0, dtype=np.int64))) for k in range(5)]
    with h5py.File(tmp_path / "x.h5", "w") as f:
        logs.create_group(f, h5py, "events")
        values, m = logs.checked_columns(logs.event_rows(applied[:3]), "events", "event")
        logs.append(f, "events", values, m)
        values, m = logs.checked_columns(logs.event_rows(applied[3:]), "events", "event")
        logs.append(f, "events", values, m)
        f["events"].attrs["count"] = 3  # as if killed before the second append raised count
    with h5py.File(tmp_path / "x.h5", "r") as f:
        got = logs.read_group(f, "events")
    assert got["time"].tolist() == [0.0, 1.0, 2.0] and got["kind"] == ["removal"] * 3
    assert [x.tolist() for x in got["ids"]] == [[0, 1], [1, 2], [2, 3]]
    assert [x.tolist() for x in got["removed"]] == [[], [0], [0, 1]]
    assert got["params"] == [{"note": [0]}, {"note": [1]}, {"note": [2]}]
    assert all(len(v) == 3 for v in got.values())
