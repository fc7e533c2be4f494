"""run_members loading members launch by launch, and with ``prefetch`` in a worker thread (issue 19): the
same rows as loading in turn and as one launch per member, failures reported with their own messages."""

import math
import threading

import numpy as np
import pytest

from avid_warp import _paths
from avid_warp.campaign import members as members_mod
from avid_warp.campaign.members import run_members

OV = {"populations[0].count": 9, "duration": 60.0, "output.record_every": 60.0}


def _members():
    rows = [{"index": k, "seed": 200 + k, "overrides": OV} for k in range(6)]
    rows.insert(2, {"index": 90, "seed": 1, "overrides": {**OV, "populations[0].mass": -1.0}})
    rows.insert(4, {"index": 91, "seed": 1, "overrides": {**OV, "bodies[0].state.a": 6.0e6}})
    rows.append({"index": 92, "seed": 1, "overrides": {**OV, "duration": 120.0, "output.record_every": 120.0}})
    return rows


def _same(a, b):
    assert [r.keys() for r in a] == [r.keys() for r in b]
    for x, y in zip(a, b):
        for key in x:
            u, v = x[key], y[key]
            assert u == v or (isinstance(u, float) and math.isnan(u) and math.isnan(v)), (x["index"], key)


@pytest.fixture(scope="module")
def sequential():
    return run_members(_paths.asset_path("scenarios/debris_field.toml"), _members(), device="cpu", max_batch=2)


def test_prefetched_members_give_the_rows_of_members_loaded_in_turn(sequential, monkeypatch):
    threads = []
    real = members_mod.loads_scenario

    def recording(*args, **kwargs):
        threads.append(threading.current_thread().name)
        return real(*args, **kwargs)

    monkeypatch.setattr(members_mod, "loads_scenario", recording)
    path = _paths.asset_path("scenarios/debris_field.toml")
    prefetched = run_members(path, _members(), device="cpu", max_batch=2, prefetch=True)
    _same(prefetched, sequential)
    assert len(threads) == len(_members())
    assert threads[0] == threading.current_thread().name  # the first launch's members: nothing runs yet
    assert any(t.startswith("avid-warp-member-load") for t in threads)
    _same(run_members(path, _members(), device="cpu", batch=False), sequential)


def test_failed_members_keep_their_messages_and_the_others_their_physics(sequential):
    failed = {r["index"]: r["error"] for r in sequential if r["status"] == "failed"}
    assert set(failed) == {90, 91}
    assert "populations[0].mass: must be > 0 kg, got -1.0" in failed[90]
    # a = 6000 km, e = 0.001 at periapsis (nu = 0): |r| = a (1 - e), at the argument of latitude 90 deg of
    # an orbit of inclination 97.8 deg and node 30 deg; its WGS84 height from astropy
    from astropy import units as u
    from astropy.coordinates import EarthLocation

    inc, node = math.radians(97.8), math.radians(30.0)
    r = 6.0e6 * (1.0 - 0.001) * np.array([-math.sin(node) * math.cos(inc), math.cos(node) * math.cos(inc),
                                          math.sin(inc)])
    height = EarthLocation.from_geocentric(*r, unit=u.m).to_geodetic("WGS84").height.to_value(u.m)
    assert f"geodetic altitude of {height:.6g} m" in failed[91]
    assert "bodies[0].state" in failed[91] and "below min_altitude = 0 m" in failed[91]
    ok = [r for r in sequential if r["status"] == "ok"]
    assert len(ok) == 7 and all(r["alive_end"] == 10 and r["reentered"] == 0 for r in ok)
    # the debris cloud's centre is 0.5 deg of the 6978 km orbit ahead: ~61 km, 20 km sigma per axis
    ahead = 2.0 * 6978137.0 * math.sin(math.radians(0.5) / 2.0)
    misses = np.array([r["min_miss"] for r in ok])
    assert np.all(misses > 0.0) and np.all(misses < ahead + 3 * 20e3 * math.sqrt(3.0))
    assert all(r["collided"] is False and math.isnan(r["t_collision"]) for r in ok)
