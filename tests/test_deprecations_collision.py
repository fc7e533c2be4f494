"""Old collision names still work for one release, with a warning, and give exactly what the new names
give: the ``radius=`` keyword of the screening functions (now ``bounding_radius=``), the ``radius``
key of ``contact.pack_geometry`` (now ``bounding_radius``), ``contact.Motion``'s ``w`` and the ``w=``
keyword of ``contact.resolve_collisions`` (now ``omega``), and the ``interval`` field of ``RECORD_DTYPE``
(now ``interval_index``; an alias field over the same bytes, which cannot warn)."""

import numpy as np
import pytest

from avid_warp import Box, Sphere
from avid_warp.collision.screen import RECORD_DTYPE, CollisionConfig, Screener, brute_force_screen, screen, sort_records
from avid_warp.collision.contact import pack_geometry

pytestmark = pytest.mark.filterwarnings("default::avid_warp._deprecated.AvidWarpDeprecationWarning")

CONFIG = CollisionConfig(10.0, mode="conjunction", conjunction_threshold=300.0)


def population(n=200, m=4, seed=4):
    """Objects on straight lines in a 6 km box at 7e6 m, a few close approaches per interval."""
    rng = np.random.default_rng(seed)
    times = np.arange(m + 1) * CONFIG.interval
    vel = rng.normal(0.0, 20.0, (n, 1, 3))
    r = rng.uniform(-3e3, 3e3, (n, 1, 3)) + np.array([7.0e6, 0.0, 0.0]) + vel * times[None, :, None]
    v = np.repeat(vel, m + 1, axis=1)
    a = np.zeros_like(r)
    return times, r, v, a, rng.uniform(1.0, 20.0, n), np.ones(n, dtype=np.int32), n


def assert_same(rec_old, rec_new):
    assert rec_old.dtype == rec_new.dtype == RECORD_DTYPE and len(rec_new) > 0
    for name in RECORD_DTYPE.names:
        np.testing.assert_array_equal(rec_old[name], rec_new[name])


def test_screener_screen_radius_keyword_warns_and_matches():
    times, r, v, a, radius, active, n = population()
    new = Screener(CONFIG).screen(times, r, v, a, bounding_radius=radius, active=active, count=n)
    with pytest.deprecated_call(match="bounding_radius="):
        old = Screener(CONFIG).screen(times, r, v, a, radius=radius, active=active, count=n)
    assert_same(old, new)


def test_screen_and_brute_force_radius_keyword_warn_and_match():
    times, r, v, a, radius, active, n = population()
    for func in (screen, brute_force_screen):
        new = func(times, r, v, a, bounding_radius=radius, active=active, count=n, config=CONFIG)
        with pytest.deprecated_call(match="bounding_radius="):
            old = func(times, r, v, a, radius=radius, active=active, count=n, config=CONFIG)
        assert_same(old, new)


def test_swept_spheres_radius_keyword_warns_and_matches():
    times, r, v, a, radius, active, n = population()
    new = Screener(CONFIG).swept_spheres(times, r, v, a, bounding_radius=radius, active=active, count=n, radial=True)
    with pytest.deprecated_call(match="bounding_radius="):
        old = Screener(CONFIG).swept_spheres(times, r, v, a, radius=radius, active=active, count=n, radial=True)
    for x_old, x_new in zip(old, new, strict=True):
        np.testing.assert_array_equal(x_old, x_new)


def test_both_radius_keywords_are_refused():
    times, r, v, a, radius, active, n = population()
    with pytest.raises(TypeError, match="bounding_radius"):
        screen(times, r, v, a, radius=radius, bounding_radius=radius, active=active, count=n, config=CONFIG)


def test_pack_geometry_radius_key_warns_and_matches():
    geom = pack_geometry([Sphere(1.5), Box(1.0, 2.0, 3.0)])
    assert "radius" not in list(geom)  # only the new key is stored
    with pytest.deprecated_call(match="bounding_radius"):
        old = geom["radius"]
    np.testing.assert_array_equal(old, geom["bounding_radius"])
    assert old[0] == 1.5


def test_record_interval_field_aliases_interval_index():
    times, r, v, a, radius, active, n = population()
    rec = Screener(CONFIG).screen(times, r, v, a, radius, active, n)
    assert len(rec) > 0 and rec["interval_index"].max() > 0
    np.testing.assert_array_equal(rec["interval"], rec["interval_index"])
    assert RECORD_DTYPE.fields["interval"][1] == RECORD_DTYPE.fields["interval_index"][1]  # same bytes
    # the alias takes no room, and writing through it writes interval_index
    assert RECORD_DTYPE.itemsize == sum(RECORD_DTYPE.fields[f][0].itemsize for f in RECORD_DTYPE.names[:-1])
    copy = rec.copy()
    copy["interval"] = 7
    assert np.all(copy["interval_index"] == 7)
    np.testing.assert_array_equal(sort_records(rec)["interval"], sort_records(rec)["interval_index"])


def test_motion_w_warns_and_means_omega():
    from avid_warp.collision.contact import Motion

    new = Motion((1.0, 2.0, 3.0), (0.0, 1.0, 0.0), omega=(0.1, 0.2, 0.3), a=(0.0, 0.0, -1.0))
    with pytest.deprecated_call(match="omega="):
        old = Motion((1.0, 2.0, 3.0), (0.0, 1.0, 0.0), w=(0.1, 0.2, 0.3), a=(0.0, 0.0, -1.0))
    assert old == new and old._fields == ("r", "v", "q", "omega", "a")
    with pytest.deprecated_call(match="Motion.omega"):
        assert new.w == new.omega == (0.1, 0.2, 0.3)
    assert Motion((0, 0, 0), (0, 0, 0), (0, 0, 0, 1), (1, 2, 3)).omega == (1, 2, 3)  # positional as before


def test_resolve_collisions_w_keyword_warns_and_matches():
    from avid_warp.collision.contact import EnergyLoss, resolve_collisions

    rng = np.random.default_rng(2)
    q = rng.normal(size=(4, 4))
    args = dict(mass=rng.uniform(1.0, 5.0, 4), inertia=rng.uniform(0.1, 1.0, (4, 3)), r=rng.normal(size=(4, 3)),
                v=rng.normal(size=(4, 3)), q=q / np.linalg.norm(q, axis=1, keepdims=True), id_a=[0, 2], id_b=[1, 3],
                point=rng.normal(size=(2, 3)), normal=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                energy_loss=EnergyLoss(fraction=0.2, tangential_share=0.5), device="cpu")
    omega = rng.normal(size=(4, 3))
    v_new, omega_new, res = resolve_collisions(omega=omega, **args)
    with pytest.deprecated_call(match="omega="):
        v_old, omega_old, res_old = resolve_collisions(w=omega, **args)
    np.testing.assert_array_equal(v_old, v_new)
    np.testing.assert_array_equal(omega_old, omega_new)
    np.testing.assert_array_equal(res_old.impulse, res.impulse)
