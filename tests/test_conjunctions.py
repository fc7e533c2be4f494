"""Conjunction rows: tca, miss distance and the RTN relative state, against closed forms and against
Kepler propagation of the two objects to the time of closest approach."""

import numpy as np
import pytest

from avid_warp.collision.conjunctions import CONJUNCTION_DTYPE, conjunction_rows, hermite_state, rtn_axes
from avid_warp.collision.screen import CollisionConfig, RECORD_DTYPE, brute_force_screen, screen
from avid_warp.dynamics.kepler import propagate
from avid_warp.frames import Earth, ecf_from_eci

from helpers import MU

R0 = 7000e3
T0 = 300.0  # both objects at the crossing point at T0 [s]
SPACING = 20.0


def dense_kepler(r0, v0, t_nodes):
    """Exact two-body dense output (n, m + 1, 3) of objects starting at r0, v0 (n, 3) at t = 0."""
    n, m1 = r0.shape[0], t_nodes.size
    r, v = np.zeros((n, m1, 3)), np.zeros((n, m1, 3))
    for j, t in enumerate(t_nodes):
        r[:, j], v[:, j] = propagate(r0, v0, np.full(n, t), mu=MU)
    a = -MU * r / np.linalg.norm(r, axis=2, keepdims=True) ** 3
    return r, v, a


def screened(r0, v0, t_nodes, threshold, radius=0.5):
    r, v, a = dense_kepler(r0, v0, t_nodes)
    config = CollisionConfig(interval=SPACING, margin=0.0, mode="conjunction", conjunction_threshold=threshold)
    n = r0.shape[0]
    records = screen(t_nodes, r, v, a, np.full(n, radius), np.ones(n, dtype=np.int32), n, config=config, device="cpu")
    return records, r, v, a, config


def crossing_orbits(d, inc):
    """a: circular, equatorial, radius R0; b: circular, inclination inc, radius R0 + d; both on the x axis at T0."""
    ra, rb = R0, R0 + d
    na, nb = np.sqrt(MU / ra**3), np.sqrt(MU / rb**3)
    ua, ub = -na * T0, -nb * T0  # argument of latitude at t = 0
    r_a = ra * np.array([np.cos(ua), np.sin(ua), 0.0])
    v_a = np.sqrt(MU / ra) * np.array([-np.sin(ua), np.cos(ua), 0.0])
    r_b = rb * np.array([np.cos(ub), np.sin(ub) * np.cos(inc), np.sin(ub) * np.sin(inc)])
    v_b = np.sqrt(MU / rb) * np.array([-np.sin(ub), np.cos(ub) * np.cos(inc), np.cos(ub) * np.sin(inc)])
    return np.array([r_a, r_b]), np.array([v_a, v_b])


def test_two_circular_orbits_crossing_at_the_node_match_the_closed_form():
    d, inc = 150.0, np.radians(40.0)
    r0, v0 = crossing_orbits(d, inc)
    t_nodes = np.arange(0.0, 2 * T0 + 0.5 * SPACING, SPACING)
    records, r, v, a, _ = screened(r0, v0, t_nodes, threshold=5e3)
    local = records[records["local_min"]]
    assert local.size == 1
    rows = conjunction_rows(local, t_nodes, r, v, a)
    assert rows.dtype == CONJUNCTION_DTYPE
    (row,) = rows
    # closed form: the distance's minimum is at T0 (r_a, r_b both on the x axis, velocities normal to it)
    va, vb = np.sqrt(MU / R0), np.sqrt(MU / (R0 + d))
    assert row["id_a"] == 0 and row["id_b"] == 1
    assert abs(row["time"] - T0) < 1e-4
    assert abs(row["miss"] - d) < 1e-6
    assert np.allclose(row["r_rtn"], [d, 0.0, 0.0], atol=1e-3)
    assert np.allclose(row["v_rtn"], [0.0, vb * np.cos(inc) - va, vb * np.sin(inc)], atol=1e-6)
    assert np.isclose(row["rel_speed"], np.hypot(vb * np.cos(inc) - va, vb * np.sin(inc)), rtol=1e-12)
    assert abs(row["miss"] - local["miss"][0]) < 1e-6  # the screening's own distance at tca
    assert not row["impact"]


def test_a_general_encounter_matches_kepler_propagation_to_tca():
    # a on an eccentric inclined orbit; b placed at T0 by its RTN offset from a, with dr . dv = 0 so T0 is
    # the time of closest approach; both propagated back to t = 0 by Kepler
    from helpers import elements_to_state

    ra_t0, va_t0 = elements_to_state(7400e3, 0.08, 1.1, 0.4, 0.7, 2.0)
    axes = rtn_axes(ra_t0[None], va_t0[None])[0]
    dr_rtn = np.array([120.0, -300.0, 410.0])
    dv_rtn = np.cross(dr_rtn, [0.3, 1.0, -0.2])
    dv_rtn *= 9000.0 / np.linalg.norm(dv_rtn)  # a 9 km/s crossing, perpendicular to the offset
    rb_t0, vb_t0 = ra_t0 + axes.T @ dr_rtn, va_t0 + axes.T @ dv_rtn
    r_start, v_start = propagate(np.array([ra_t0, rb_t0]), np.array([va_t0, vb_t0]), np.full(2, -T0), mu=MU)
    # a third object far away adds no record
    far_r, far_v = propagate(ra_t0[None] * 1.2, va_t0[None] / np.sqrt(1.2), np.full(1, -T0), mu=MU)
    r0, v0 = np.vstack([r_start, far_r]), np.vstack([v_start, far_v])
    t_nodes = np.arange(0.0, 2 * T0 + 0.5 * SPACING, SPACING)
    records, r, v, a, config = screened(r0, v0, t_nodes, threshold=2e3)
    assert records.size == 1
    (row,) = conjunction_rows(records, t_nodes, r, v, a)
    # against the construction
    assert abs(row["time"] - T0) < 1e-5
    assert abs(row["miss"] - np.linalg.norm(dr_rtn)) < 1e-4
    assert np.allclose(row["r_rtn"], dr_rtn, atol=2e-3)
    assert np.allclose(row["v_rtn"], dv_rtn, atol=1e-6 * 9000.0)
    # against Kepler propagation of both objects to the found tca (no interpolation)
    rk, vk = propagate(r0[:2], v0[:2], np.full(2, row["time"]), mu=MU)
    ax = rtn_axes(rk[:1], vk[:1])[0]
    assert np.allclose(row["r_rtn"], ax @ (rk[1] - rk[0]), atol=1e-3)
    assert np.allclose(row["v_rtn"], ax @ (vk[1] - vk[0]), atol=1e-6)
    # the all-pairs reference screening gives the same row
    ref = brute_force_screen(t_nodes, r, v, a, np.full(3, 0.5), np.ones(3, dtype=np.int32), 3, config=config)
    (row_ref,) = conjunction_rows(ref, t_nodes, r, v, a)
    assert abs(row_ref["time"] - row["time"]) < 1e-6 and np.allclose(row_ref["r_rtn"], row["r_rtn"], atol=1e-4)


def test_hermite_state_reproduces_nodes_and_a_quintic_exactly():
    # a quintic path in time is reproduced exactly by the quintic Hermite interpolant on any interval
    t_nodes = np.array([0.0, 7.0, 15.0])
    coef = np.array([[1e6, -2e3, 4.0], [30.0, 7.0, -1.0], [0.5, -0.2, 0.1], [1e-2, 3e-3, -2e-3],
                     [-4e-4, 1e-4, 2e-4], [3e-6, -1e-6, 5e-6]])

    def path(t, der):
        t = np.asarray(t, dtype=float)
        out = 0.0
        for k in range(der, 6):
            out = out + coef[k] * (np.prod(range(k - der + 1, k + 1)) * t[..., None] ** (k - der))
        return out

    r, v, a = (path(t_nodes, k)[None] for k in range(3))
    t = np.array([0.0, 3.3, 7.0, 11.1, 15.0])
    pos, vel = hermite_state(t_nodes, r, v, a, np.zeros(t.size, dtype=int), t)
    assert np.allclose(pos, path(t, 0), rtol=1e-14, atol=1e-8)
    assert np.allclose(vel, path(t, 1), rtol=1e-12, atol=1e-10)
    assert np.array_equal(pos[[0, 2, 4]], r[0])  # node values exactly


def test_ecf_dense_output_gives_the_eci_rtn_state():
    d, inc = 150.0, np.radians(40.0)
    r0, v0 = crossing_orbits(d, inc)
    t_nodes = np.arange(0.0, 2 * T0 + 0.5 * SPACING, SPACING)
    records, r, v, a, _ = screened(r0, v0, t_nodes, threshold=5e3)
    local = records[records["local_min"]]
    eci = conjunction_rows(local, t_nodes, r, v, a)
    earth = Earth()
    # the same dense output in ECF (the records' tca from the ECI screening: the distance is frame-free)
    rf, vf, af = (np.zeros_like(x) for x in (r, v, a))
    for j, t in enumerate(t_nodes):
        rf[:, j], vf[:, j], af[:, j] = ecf_from_eci(earth, t, r[:, j], v[:, j], a[:, j])
    ecf = conjunction_rows(local, t_nodes, rf, vf, af, frame="ECF", earth=earth)
    assert np.allclose(ecf["r_rtn"], eci["r_rtn"], atol=1e-6) and np.allclose(ecf["v_rtn"], eci["v_rtn"], atol=1e-8)


def test_bad_inputs_are_refused_naming_the_field():
    t_nodes = np.array([0.0, 10.0])
    dense = np.zeros((2, 2, 3))
    rec = np.zeros(1, dtype=RECORD_DTYPE)
    rec["id_a"], rec["id_b"], rec["tca"] = 0, 1, 20.0
    with pytest.raises(ValueError, match=r"records\[0\].tca = 20.0 s must lie in the span of t_nodes"):
        conjunction_rows(rec, t_nodes, dense, dense, dense)
    rec["tca"], rec["id_b"] = 5.0, 2
    with pytest.raises(ValueError, match=r"record ids must be object indices in \[0, 2\) of dense_r, got 2"):
        conjunction_rows(rec, t_nodes, dense, dense, dense)
    with pytest.raises(TypeError, match="RECORD_DTYPE"):
        conjunction_rows(np.zeros(1), t_nodes, dense, dense, dense)
    with pytest.raises(ValueError, match=r"dense_r must have shape \(n_obj, 2, 3\), got \(2, 2\)"):
        conjunction_rows(rec, t_nodes, np.zeros((2, 2)), dense, dense)
    with pytest.raises(ValueError, match="frame 'ECF' needs earth="):
        conjunction_rows(rec, t_nodes, dense, dense, dense, frame="ECF")
    with pytest.raises(ValueError, match="t_nodes must be"):
        conjunction_rows(rec, [0.0, 0.0], dense, dense, dense)
    assert conjunction_rows(rec[:0], t_nodes, dense, dense, dense).size == 0


def test_warp_dense_arrays_give_the_numpy_rows():
    wp = pytest.importorskip("warp")
    d, inc = 150.0, np.radians(40.0)
    r0, v0 = crossing_orbits(d, inc)
    # 40 objects: the pair plus 38 far ones (ids 2..39), so only the pair's rows are copied
    extra_r = r0[0] * np.linspace(1.1, 1.5, 38)[:, None]
    extra_v = v0[0] / np.sqrt(np.linspace(1.1, 1.5, 38))[:, None]
    t_nodes = np.arange(0.0, 2 * T0 + 0.5 * SPACING, SPACING)
    records, r, v, a, _ = screened(np.vstack([r0, extra_r]), np.vstack([v0, extra_v]), t_nodes, threshold=5e3)
    local = records[records["local_min"]]
    assert local.size == 1
    ref = conjunction_rows(local, t_nodes, r, v, a)
    dev = [wp.array(x, dtype=wp.vec3d, device="cpu") for x in (r, v, a)]
    rows = conjunction_rows(local, t_nodes, *dev)
    for name in CONJUNCTION_DTYPE.names:
        np.testing.assert_array_equal(rows[name], ref[name], err_msg=name)
