"""Aerodynamic tables and loads: the device interpolation against ``scipy.interpolate.RegularGridInterpolator``
(and the NumPy twin), clamping at the axis ends, the body-axes force and torque against hand formulas
of the wind-axes convention, Mach from the atmosphere's temperature, the Knudsen axis, and the CSV
reader's errors (file, line, column, range)."""

import math

import numpy as np
import pytest

from avid_warp.environment import AERO_COEFFICIENTS, Aero, AeroCoefficients, AeroTable, aero_struct

RNG = np.random.default_rng(15)
MACH = np.array([0.3, 0.8, 0.95, 1.2, 2.0, 5.0, 20.0])  # non-uniform
ALPHA = np.radians([-180.0, -30.0, -10.0, 0.0, 4.0, 15.0, 45.0, 180.0])
ALTITUDE = np.array([0.0, 10e3, 40e3, 120e3])


def _grid_table():
    cd = RNG.uniform(0.1, 2.0, (7, 8, 4))
    cm = RNG.uniform(-0.5, 0.5, (7, 8, 4))
    # given in another axis order than the device's: the constructor reorders
    return AeroTable({"altitude": ALTITUDE, "alpha": ALPHA, "mach": MACH},
                     {"CD": cd.transpose(2, 1, 0), "Cm": cm.transpose(2, 1, 0)}), cd, cm


def _device_coefficients(tables, table_index, points, device):
    import warp as wp

    from avid_warp.kernels import aero as ka

    n = len(points)
    s = aero_struct(tables, [0], [1.0], [1.0], np.zeros((1, 3)), device)
    out = wp.full((n, 6), np.nan, dtype=wp.float64, device=device)  # poisoned: unwritten entries fail
    wp.launch(ka.aero_coefficients_kernel, dim=n, device=device,
              inputs=[s, wp.array(np.full(n, table_index, dtype=np.int32), device=device),
                      wp.array(points, dtype=wp.float64, device=device)], outputs=[out])
    return out.numpy()


def _device_loads(aero, rho, temperature, altitude, v_rel_body, device):
    """(force, torque) [N, N m] of one ``Aero`` body at each row of v_rel_body."""
    import warp as wp

    from avid_warp.kernels import aero as ka

    n = len(v_rel_body)
    s = aero_struct([aero.table], np.zeros(n, dtype=np.int32), np.full(n, aero.ref_area), np.full(n, aero.ref_length),
                    np.tile(aero.cop_body, (n, 1)), device)
    f = wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=device)
    m = wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=device)

    def col(x, dtype=wp.float64):
        return wp.array(np.broadcast_to(np.asarray(x, dtype=np.float64), (n,)).copy(), dtype=dtype, device=device)

    wp.launch(ka.aero_loads_kernel, dim=n, device=device,
              inputs=[s, wp.array(np.arange(n, dtype=np.int32), device=device), col(rho), col(temperature), col(altitude),
                      wp.array(np.asarray(v_rel_body, dtype=np.float64), dtype=wp.vec3d, device=device)],
              outputs=[f, m])
    return f.numpy(), m.numpy()


# -- interpolation ---------------------------------------------------------------------------------

def test_interpolation_matches_scipy_inside_and_clamps_outside(device):
    from scipy.interpolate import RegularGridInterpolator

    table, cd, cm = _grid_table()
    assert table.shape == (7, 8, 4) and tuple(table.axes) == ("mach", "alpha", "altitude")
    n = 3000
    pts = np.zeros((n, 5))
    pts[:, 0] = RNG.uniform(0.0, 30.0, n)  # beyond both Mach ends
    pts[:, 1] = RNG.uniform(-math.pi, math.pi, n)
    pts[:, 2] = RNG.uniform(-1.0, 1.0, n)  # beta: not an axis of this table, ignored
    pts[:, 3] = RNG.uniform(-5e3, 200e3, n)
    pts[:3, :] = [[MACH[2], ALPHA[4], 0.0, ALTITUDE[1], 0.0], [MACH[0], ALPHA[0], 0, ALTITUDE[0], 0],
                  [MACH[-1], ALPHA[-1], 0, ALTITUDE[-1], 0]]  # nodes, corners
    got = _device_coefficients([AeroCoefficients(cd=9.0), table], 1, pts, device)
    clipped = np.stack([np.clip(pts[:, 0], MACH[0], MACH[-1]), pts[:, 1],
                        np.clip(pts[:, 3], ALTITUDE[0], ALTITUDE[-1])], axis=-1)
    for k, ref in ((0, cd), (4, cm)):
        expected = RegularGridInterpolator((MACH, ALPHA, ALTITUDE), ref)(clipped)
        np.testing.assert_allclose(got[:, k], expected, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(got[:, [1, 2, 3, 5]], 0.0)  # absent coefficients
    assert got[0, 0] == pytest.approx(cd[2, 4, 1], abs=1e-15)
    host = table.evaluate(mach=pts[:, 0], alpha=pts[:, 1], altitude=pts[:, 3])
    np.testing.assert_allclose(got, host, rtol=0, atol=1e-13)


def test_five_axis_table_matches_scipy(device):
    from scipy.interpolate import RegularGridInterpolator

    axes = {"mach": [0.5, 2.0, 6.0], "alpha": np.radians([-10.0, 0.0, 20.0]), "beta": np.radians([-5.0, 5.0]),
            "altitude": [0.0, 30e3, 60e3], "knudsen": [1e-4, 1e-2, 1.0, 100.0]}
    shape = tuple(len(v) for v in axes.values())
    coefs = {c: RNG.uniform(-1.0, 1.0, shape) for c in AERO_COEFFICIENTS}
    table = AeroTable(axes, coefs)
    n = 2000
    lo = [v[0] for v in axes.values()]
    hi = [v[-1] for v in axes.values()]
    pts = np.stack([RNG.uniform(a, b, n) for a, b in zip(lo[:4], hi[:4])]
                   + [RNG.uniform(-4.0, 2.0, n)], axis=-1)  # log10 Kn
    got = _device_coefficients([table], 0, pts, device)
    grid = [np.asarray(v, dtype=float) for v in axes.values()]
    grid[4] = np.log10(grid[4])  # the Knudsen axis interpolates in log10 Kn
    for k, c in enumerate(AERO_COEFFICIENTS):
        np.testing.assert_allclose(got[:, k], RegularGridInterpolator(grid, coefs[c])(pts), rtol=0, atol=1e-13)
    host = table.evaluate(mach=pts[:, 0], alpha=pts[:, 1], beta=pts[:, 2], altitude=pts[:, 3], knudsen=10 ** pts[:, 4])
    np.testing.assert_allclose(got, host, rtol=0, atol=1e-13)


def test_constant_coefficients_are_a_one_node_table(device):
    c = AeroCoefficients(cd=1.1, cl=0.2, cy=-0.3, cl_roll=0.01, cm=-0.02, cn=0.03)
    assert c.shape == () and c.axes == {}
    got = _device_coefficients([c], 0, RNG.uniform(0, 3, (5, 5)), device)
    np.testing.assert_array_equal(got, np.tile([1.1, 0.2, -0.3, 0.01, -0.02, 0.03], (5, 1)))
    np.testing.assert_array_equal(c.evaluate(), [[1.1, 0.2, -0.3, 0.01, -0.02, 0.03]])


def test_single_node_axes_are_dropped():
    t = AeroTable({"mach": [2.0], "alpha": [0.0, 0.1]}, {"CD": [[1.0, 2.0]]})
    assert tuple(t.axes) == ("alpha",) and t.evaluate(alpha=0.05)[0, 0] == pytest.approx(1.5)


# -- loads against hand formulas ---------------------------------------------------------------------

def _wind_axes(alpha, beta):
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    x_w = np.array([ca * cb, sb, sa * cb])
    z_w = np.array([-sa, 0.0, ca])
    return x_w, np.cross(z_w, x_w), z_w


def test_force_and_torque_directions_against_hand_formulas(device):
    cd, cl, cy, croll, cm, cn = 1.3, 0.4, -0.25, 0.02, -0.05, 0.07
    aero = Aero(AeroCoefficients(cd=cd, cl=cl, cy=cy, cl_roll=croll, cm=cm, cn=cn), ref_area=2.5, ref_length=1.7,
                cop_body=(-0.4, 0.1, 0.05))
    rho, temperature, speed = 0.02, 250.0, 3000.0
    angles = [(0.0, 0.0), (0.1, 0.0), (-0.3, 0.05), (2.5, -0.7), (math.pi, 0.0), (0.0, 0.5 * math.pi)]
    v = np.array([speed * _wind_axes(a, b)[0] for a, b in angles])
    force, torque = _device_loads(aero, rho, temperature, 50e3, v, device)
    q_s = 0.5 * rho * speed ** 2 * 2.5
    for k, (a, b) in enumerate(angles):
        x_w, y_w, z_w = _wind_axes(a, b)
        expected = q_s * (-cd * x_w + cy * y_w - cl * z_w)
        np.testing.assert_allclose(force[k], expected, rtol=1e-13, atol=1e-9 * q_s)
        assert np.dot(force[k], x_w) == pytest.approx(-q_s * cd, rel=1e-13)  # drag against the motion
        expected_torque = q_s * 1.7 * np.array([croll, cm, cn]) + np.cross(aero.cop_body, expected)
        np.testing.assert_allclose(torque[k], expected_torque, rtol=1e-12, atol=1e-9 * q_s)
    # at small positive alpha the lift points to -z body (up, body z down) and a CoP behind the CoM
    # gives a nose-down (restoring) pitching moment from the drag's normal component
    a = 0.1
    f, m = _device_loads(Aero(AeroCoefficients(cd=1.0, cl=0.5), 1.0, cop_body=(-0.5, 0, 0)), 1.0, 288.15, 0.0,
                         [100.0 * _wind_axes(a, 0.0)[0]], device)
    assert f[0, 2] < 0.0 and m[0, 1] < 0.0
    assert m[0, 1] == pytest.approx(-0.5 * 0.5 * 100.0 ** 2 * (0.5 * math.cos(a) + 1.0 * math.sin(a)), rel=1e-13)


def test_no_load_without_table_at_rest_or_in_vacuum(device):
    import warp as wp

    from avid_warp.kernels import aero as ka

    table = AeroCoefficients(cd=2.0)
    s = aero_struct([table], np.array([-1, 0, 0], dtype=np.int32), np.ones(3), np.ones(3), np.zeros((3, 3)), device)
    f = wp.full(3, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=device)
    m = wp.full(3, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=device)
    wp.launch(ka.aero_loads_kernel, dim=3, device=device,
              inputs=[s, wp.array([0, 1, 2], dtype=wp.int32, device=device),
                      wp.array([1.0, 1.0, 0.0], dtype=wp.float64, device=device),
                      wp.array([288.0] * 3, dtype=wp.float64, device=device), wp.zeros(3, dtype=wp.float64, device=device),
                      wp.array([[100.0, 0, 0], [0, 0, 0], [100.0, 0, 0]], dtype=wp.vec3d, device=device)],
              outputs=[f, m])
    np.testing.assert_array_equal(f.numpy(), 0.0)
    np.testing.assert_array_equal(m.numpy(), 0.0)


def test_mach_from_the_temperature_and_knudsen_from_the_density(device):
    """CD linear in Mach (and in log10 Kn): the force gives back sqrt(1.4 R T) and the mean free path."""
    mach_table = AeroTable({"mach": [0.0, 10.0]}, {"CD": [0.0, 10.0]})  # CD = Mach
    temperature, speed, rho = 216.65, 800.0, 0.3
    f, _ = _device_loads(Aero(mach_table, 1.0), rho, temperature, 0.0, [[speed, 0.0, 0.0]], device)
    a = math.sqrt(1.4 * 8314.32 / 28.9644 * temperature)  # U.S. Standard Atmosphere 1976 gas constant
    assert a == pytest.approx(295.07, abs=0.01)  # the standard's speed of sound at 11-20 km
    assert -f[0, 0] == pytest.approx(0.5 * rho * speed ** 2 * speed / a, rel=1e-13)
    kn_table = AeroTable({"knudsen": [1e-6, 1e2]}, {"CD": [-6.0, 2.0]})  # CD = log10 Kn
    length, rho = 0.5, 1e-4  # Kn = 1.6e-3
    f, _ = _device_loads(Aero(kn_table, 1.0, ref_length=length), rho, temperature, 0.0, [[speed, 0.0, 0.0]], device)
    mfp = 6.6328e-8 * 1.225 / rho  # the standard's sea-level mean free path, scaled by 1/rho
    assert -f[0, 0] / (0.5 * rho * speed ** 2) == pytest.approx(math.log10(mfp / length), abs=1e-4)


# -- CSV ---------------------------------------------------------------------------------------------

def _write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_csv_round_trip_any_row_order_and_units(tmp_path):
    rows = ["# source: test", "mach [-], alpha [deg], altitude [km], CD [-], Cm"]
    cd = {}
    for m in (0.5, 2.0):
        for a in (-10.0, 0.0, 10.0):
            for h in (0.0, 50.0):
                cd[m, a, h] = 1.0 + m + 0.01 * a + 0.001 * h
    for (m, a, h) in sorted(cd, key=lambda k: (k[2], -k[1], k[0])):  # scrambled order
        rows.append(f"{m},{a},{h},{cd[m, a, h]},{-0.1 * a}")
    t = AeroTable.from_csv(_write(tmp_path, "\n".join(rows)))
    np.testing.assert_allclose(t.axes["alpha"], np.radians([-10.0, 0.0, 10.0]), rtol=1e-15)
    np.testing.assert_allclose(t.axes["altitude"], [0.0, 50e3])
    assert t.source == "source: test" and t.coefficient_names == ("CD", "Cm")
    assert t.coefficient("CD")[1, 2, 1] == pytest.approx(cd[2.0, 10.0, 50.0])
    assert t.evaluate(mach=2.0, alpha=math.radians(5.0), altitude=25e3)[0, 4] == pytest.approx(-0.5)
    aero = Aero(str(tmp_path / "t.csv"), ref_area=1.0)  # a path is read with from_csv
    assert aero.table.shape == (2, 3, 2)


@pytest.mark.parametrize("text, message", [
    ("", "no header line"),
    ("mach, CD\n0,1\n", "'mach' needs its unit in brackets, one of [-]"),
    ("alpha [grad], CD\n0,1\n", "'alpha' needs its unit in brackets, one of [deg], [rad]"),
    ("mach [-], cd\n0,1\n", "column 2 'cd' is neither an axis"),
    ("mach [-], CL [m]\n0,1\n", "column 2 'CL' is dimensionless"),
    ("mach [-], alpha [deg]\n0,1\n", "no coefficient column"),
    ("mach [-], CD, CD\n0,1,1\n", "CD appear more than once"),
    ("mach [-], CD\n", "no data rows"),
    ("mach [-], CD\n0,1\n1,nan\n", "t.csv:3: column 2 'CD' must be finite, got 'nan'"),
    ("mach [-], CD\n0,1\n1,x\n", "t.csv:3: column 2 'CD' must be a number, got 'x'"),
    ("mach [-], CD\n0,1\n1\n", "t.csv:3: 1 values, the header has 2 columns"),
    ("mach [-], CD\n-1,1\n1,1\n", "t.csv:2: column 1 'mach [-]' must be in [0, 100], got '-1'"),
    ("alpha [deg], CD\n0,1\n200,1\n", "t.csv:3: column 1 'alpha [deg]' must be in [-180, 180] deg, got '200'"),
    ("mach [-], CD\n0,1\n1,2000\n", "t.csv:3: column 2 'CD' must be in [-1000, 1000], got '2000'"),
    ("mach [-], CD\n0,1\n0,2\n", "t.csv:3: duplicate grid node (same axis values as line 2)"),
    ("mach [-], alpha [deg], CD\n0,0,1\n0,5,1\n1,0,1\n", "not a full regular grid: 3 rows for 2 x 2 = 4 nodes"),
    ("mach [-], alpha [deg], CD\n0,0,1\n0,5,1\n1,0,1\n", "missing e.g. mach=1, alpha=5"),
    ("knudsen [-], CD\n0,1\n1,1\n", "'knudsen [-]' must be in [1e-12, 1e+12]"),
])
def test_csv_errors_name_file_line_column_and_range(tmp_path, text, message):
    with pytest.raises(ValueError) as e:
        AeroTable.from_csv(_write(tmp_path, text))
    assert message in str(e.value) and "t.csv" in str(e.value)


@pytest.mark.parametrize("build, error, message", [
    (lambda: AeroTable({"mach": [0.0, 1.0, 1.0]}, {"CD": [1, 2, 3]}), ValueError, "strictly increasing (no duplicates)"),
    (lambda: AeroTable({"mach": [1.0, 0.5]}, {"CD": [1, 2]}), ValueError, "node 1 = 0.5 after 1.0"),
    (lambda: AeroTable({"speed": [1.0, 2.0]}, {"CD": [1, 2]}), ValueError, "unknown axis 'speed'"),
    (lambda: AeroTable({"mach": [0.0, 1.0]}, {"CD": [1.0, np.nan]}), ValueError, "CD must be finite in [-1000, 1000]"),
    (lambda: AeroTable({"mach": [0.0, 1.0]}, {"CD": [1.0, 2.0, 3.0]}), ValueError, "has shape (3,), the axes (mach) need (2,)"),
    (lambda: AeroTable({"mach": [0.0, 1.0]}, {"cx": [1.0, 2.0]}), ValueError, "unknown coefficient 'cx'"),
    (lambda: AeroTable({"mach": [0.0, 1.0]}, {}), ValueError, "no coefficients"),
    (lambda: AeroTable({"alpha": [0.0, 4.0]}, {"CD": [1, 2]}), ValueError, "in [-180, 180] deg (SI in the constructor)"),
    (lambda: AeroCoefficients(cd="1"), TypeError, "AeroCoefficients.CD must be a number"),
    (lambda: Aero(AeroCoefficients(cd=1.0), ref_area=0.0), ValueError, "Aero.ref_area [m^2] must be in (0, 1e+06]"),
    (lambda: Aero(AeroCoefficients(cd=1.0), ref_area=1.0, ref_length=-1), ValueError, "Aero.ref_length [m] must be in"),
    (lambda: Aero(AeroCoefficients(cd=1.0), 1.0, cop_body=(0, np.inf, 0)), ValueError, "Aero.cop_body [m] must be 3 finite"),
    (lambda: Aero(AeroCoefficients(cd=1.0), 1.0, cop_body=(0, 0)), ValueError, "Aero.cop_body [m] must be 3 finite"),
    (lambda: Aero({"CD": 1.0}, 1.0), TypeError, "Aero.table must be an AeroTable"),
])
def test_constructor_errors(build, error, message):
    with pytest.raises(error) as e:
        build()
    assert message in str(e.value)


def test_wrench_in_eci_and_ecf_against_numpy(device):
    """``aero_wrench``: relative wind v - omega_E x r, density, temperature and geodetic height of the
    atmosphere, body-axes loads turned to the simulation frame; ECI and ECF give one physical force."""
    import warp as wp

    from avid_warp.attitude import quat_to_matrix
    from avid_warp.coords.geodetic import geodetic_bowring
    from avid_warp.environment import ExponentialAtmosphere
    from avid_warp.kernels import aero as ka

    table, _, _ = _grid_table()
    atm = ExponentialAtmosphere()
    n, omega_e = 64, 7.292115e-5
    radius = 6378137.0 + RNG.uniform(5e3, 110e3, n)
    u = RNG.normal(size=(n, 3))
    r_eci = radius[:, None] * u / np.linalg.norm(u, axis=1)[:, None]
    v_eci = RNG.normal(0.0, 3000.0, (n, 3))
    q = RNG.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    t = RNG.uniform(0.0, 1e4, n)
    theta = 0.3 + omega_e * t
    cop = np.array([-0.3, 0.02, 0.01])
    s = aero_struct([table], np.zeros(n, dtype=np.int32), np.full(n, 0.7), np.full(n, 1.9), np.tile(cop, (n, 1)), device)

    def launch(ecf, r, v, quat):
        f = wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=device)
        m = wp.full(n, wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=device)
        arrays = [wp.array(x, dtype=d, device=device) for x, d in ((t, wp.float64), (theta, wp.float64),
                                                                   (r, wp.vec3d), (v, wp.vec3d), (quat, wp.quatd))]
        wp.launch(ka.aero_wrench_kernel, dim=n, inputs=[s, atm.device_struct(device), ecf, omega_e] + arrays,
                  outputs=[f, m], device=device)
        return f.numpy(), m.numpy()

    f_eci, m_eci = launch(0, r_eci, v_eci, q)
    # reference: the same formulas in NumPy
    rz = np.array([[[c, s_, 0.0], [-s_, c, 0.0], [0.0, 0.0, 1.0]] for c, s_ in zip(np.cos(theta), np.sin(theta))])
    r_ecf = np.einsum("nij,nj->ni", rz, r_eci)  # Rz(-theta) r
    v_rel = v_eci - np.cross([0.0, 0.0, omega_e], r_eci)
    rot = quat_to_matrix(q)
    body = np.einsum("nji,nj->ni", rot, v_rel)
    speed = np.linalg.norm(body, axis=1)
    alpha, beta = np.arctan2(body[:, 2], body[:, 0]), np.arcsin(body[:, 1] / speed)
    rho, temp = atm.density(r_ecf), atm.temperature_at(r_ecf)
    h = geodetic_bowring(r_ecf)[1]
    mach = speed / np.sqrt(1.4 * 8314.32 / 28.9644 * temp)
    c = table.evaluate(mach=mach, alpha=alpha, altitude=h)
    q_s = 0.5 * rho * speed ** 2 * 0.7
    for k in range(n):
        x_w, y_w, z_w = _wind_axes(alpha[k], beta[k])
        fb = q_s[k] * (-c[k, 0] * x_w + c[k, 2] * y_w - c[k, 1] * z_w)
        np.testing.assert_allclose(f_eci[k], rot[k] @ fb, rtol=1e-10, atol=1e-10 * q_s[k])
        np.testing.assert_allclose(m_eci[k], q_s[k] * 1.9 * c[k, 3:] + np.cross(cop, fb), rtol=1e-10, atol=1e-10 * q_s[k])
    # the same states in ECF: r_ecf, v_ecf = Rz(-theta) (v - omega x r), q_ecf = Rz(-theta) q
    v_ecf = np.einsum("nij,nj->ni", rz, v_rel)
    half = -0.5 * theta
    qz = np.stack([np.zeros(n), np.zeros(n), np.sin(half), np.cos(half)], axis=-1)
    from avid_warp.attitude import qmul

    f_ecf, m_ecf = launch(1, r_ecf, v_ecf, qmul(qz, q))
    np.testing.assert_allclose(np.einsum("nji,nj->ni", rz, f_ecf), f_eci, rtol=1e-9, atol=1e-9 * np.max(q_s))
    np.testing.assert_allclose(m_ecf, m_eci, rtol=1e-9, atol=1e-9 * np.max(q_s))
