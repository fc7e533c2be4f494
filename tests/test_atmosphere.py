"""Atmosphere models: Vallado's exponential table against its closed form, the NRLMSIS 2.1 table against
direct ``pymsis`` calls, the device function against the NumPy twin, co-rotation, local-time
dependence and input checks. One small table per module keeps the file fast (about 1 s to sample)."""

import datetime as dt
import math

import numpy as np
import pytest

from avid_warp.coords import geodetic_to_ecf
from avid_warp.environment import VALLADO_TABLE_8_4, ExponentialAtmosphere, MsisAtmosphere, read_space_weather

EPOCH = dt.datetime(2026, 3, 20, 6, 0)  # 06:00 UTC: the first slot (00:00) lies before t = 0
F107, F107A, AP = (150.0, 180.0), (150.0, 155.0), (15.0, 30.0)  # two days of different activity
GRID = dict(altitude_min=100e3, altitude_max=1000e3, altitude_step=10e3, latitude_step=math.radians(5.0),
            lst_step=3600.0, time_step=10800.0)


@pytest.fixture(scope="module")
def msis_table():
    return MsisAtmosphere(EPOCH, f107=F107, f107a=F107A, ap=AP, **GRID)


def _device_eval(model, r_ecf, theta, t, device):
    """(density, temperature) from the device kernel, outputs poisoned with NaN first."""
    import warp as wp

    from avid_warp.kernels import atmosphere as ka

    n = len(r_ecf)
    rho = wp.full(n, np.nan, dtype=wp.float64, device=device)
    temp = wp.full(n, -1.0, dtype=wp.float64, device=device)
    inputs = [wp.array(r_ecf, dtype=wp.vec3d, device=device), wp.array(theta, dtype=wp.float64, device=device),
              wp.array(t, dtype=wp.float64, device=device), model.device_struct(device), rho, temp]
    wp.launch(ka.atmosphere_kernel, dim=n, inputs=inputs, device=device)
    alone = wp.full(n, np.nan, dtype=wp.float64, device=device)
    wp.launch(ka.density_kernel, dim=n, inputs=inputs[:4] + [alone], device=device)
    np.testing.assert_array_equal(alone.numpy(), rho.numpy())  # one result, whichever function
    return rho.numpy(), temp.numpy()


def _points(rng, n, h_lo, h_hi):
    lla = np.stack([np.arcsin(rng.uniform(-1.0, 1.0, n)), rng.uniform(-np.pi, np.pi, n),
                    rng.uniform(h_lo, h_hi, n)], axis=-1)
    return lla, geodetic_to_ecf(lla)


def test_bowring_geodetic_against_the_exact_inverse():
    """The kernels' one-step geodetic (and its NumPy twin) against coords' exact inverse, -10 km to GEO."""
    from avid_warp.coords.geodetic import WGS84, ecf_to_geodetic_position
    from avid_warp.coords.geodetic import geodetic_bowring

    rng = np.random.default_rng(2)
    lla, r = _points(rng, 20000, -10e3, 36000e3)
    r = np.vstack([r, [[0.0, 0.0, 7e6], [0.0, 0.0, -7e6], [7e6, 0.0, 0.0]]])  # poles, equator
    exact = ecf_to_geodetic_position(r, WGS84)
    lat, h = geodetic_bowring(r)
    assert np.max(np.abs(h - exact[:, 2])) < 3e-8
    assert np.max(np.abs(lat - exact[:, 0])) < 1e-8


# -- exponential model -----------------------------------------------------------------------------

def test_exponential_closed_form_at_band_edges_and_inside():
    model = ExponentialAtmosphere()
    for k, (h0, rho0, scale) in enumerate(VALLADO_TABLE_8_4):
        top = VALLADO_TABLE_8_4[k + 1][0] if k + 1 < len(VALLADO_TABLE_8_4) else h0 + 200.0
        for h_km in (h0, h0 + 0.37 * (top - h0), top - 1e-6):
            expected = rho0 * math.exp(-(h_km - h0) / scale)
            assert model.density_at_altitude(h_km * 1e3) == pytest.approx(expected, rel=1e-12), (k, h_km)


def test_exponential_table_is_continuous_at_band_bases():
    """Vallado's rows continue each other to < 2e-4 (the 25 km base, 0.14 %, is the one exception)."""
    model = ExponentialAtmosphere()
    for h0_km, _, _ in VALLADO_TABLE_8_4[1:]:
        below, above = model.density_at_altitude(h0_km * 1e3 - 1e-7), model.density_at_altitude(h0_km * 1e3)
        assert abs(below / above - 1.0) < (2e-3 if h0_km == 25.0 else 2e-4), h0_km


def test_exponential_height_is_geodetic():
    """Over the pole the height is measured from the polar radius (a spherical altitude would be 21 km
    higher: a third of a scale height at 400 km)."""
    model = ExponentialAtmosphere()
    b = 6378137.0 * (1.0 - 1.0 / 298.257223563)
    r_pole = np.array([[0.0, 0.0, b + 400e3]])
    assert model.density(r_pole)[0] == pytest.approx(3.725e-12, rel=1e-9)


def test_exponential_device_matches_host(device):
    rng = np.random.default_rng(3)
    _, r = _points(rng, 512, -5e3, 1500e3)
    model = ExponentialAtmosphere()
    theta, t = rng.uniform(0, 6.3, 512), rng.uniform(0, 1e6, 512)
    rho, temp = _device_eval(model, r, theta, t, device)
    np.testing.assert_allclose(rho, model.density(r), rtol=1e-12)
    np.testing.assert_allclose(temp, model.temperature_at(r), rtol=1e-13)  # U.S. Standard Atmosphere 1976


# U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), Table I: kinetic temperature [K] at geometric
# altitude [km] (below 80 km equal to the molecular-scale temperature the profile gives there)
USSA1976_TABLE_I = ((0.0, 288.150), (5.0, 255.676), (10.0, 223.252), (15.0, 216.650), (25.0, 221.552),
                    (30.0, 226.509), (50.0, 270.650), (60.0, 247.021), (70.0, 219.585), (80.0, 198.639),
                    (90.0, 186.87), (100.0, 195.08), (110.0, 240.00), (120.0, 360.00), (150.0, 634.39),
                    (200.0, 854.56), (300.0, 976.01), (500.0, 999.24), (1000.0, 1000.00))


def test_ussa1976_temperature_against_the_standards_table(device):
    from avid_warp.environment import ussa1976_temperature

    h = np.array([z for z, _ in USSA1976_TABLE_I]) * 1e3
    expected = np.array([t for _, t in USSA1976_TABLE_I])
    np.testing.assert_allclose(ussa1976_temperature(h), expected, atol=6e-3)  # the table's rounding
    b = 6378137.0 * (1.0 - 1.0 / 298.257223563)
    r = np.stack([np.zeros_like(h), np.zeros_like(h), b + h], axis=-1)  # over the pole: geodetic h exact
    _, temp = _device_eval(ExponentialAtmosphere(), r, np.zeros(len(h)), np.zeros(len(h)), device)
    np.testing.assert_allclose(temp, ussa1976_temperature(h), rtol=1e-12, atol=1e-9)
    # continuous (to the standard's rounded constants) at the layer bases except the 0.079 K step at 86 km (molecular-scale to kinetic)
    for z in (11e3, 20e3, 32e3, 47e3, 51e3, 71e3, 91e3, 110e3, 120e3):
        zg = z if z > 86e3 else z * 6356766.0 / (6356766.0 - z)  # geometric height of a geopotential base
        assert abs(ussa1976_temperature(zg - 1e-6) - ussa1976_temperature(zg + 1e-6)) < 5e-4, z  # 110 km: 3e-4 K
    assert ussa1976_temperature(86e3 - 1e-6) - ussa1976_temperature(86e3) == pytest.approx(0.0787, abs=2e-3)


# -- NRLMSIS table ---------------------------------------------------------------------------------

def test_msis_table_device_matches_host(msis_table, device):
    """Inside and outside the altitude grid (the extrapolated lines), over both days and the ramp."""
    rng = np.random.default_rng(4)
    _, r = _points(rng, 1024, 20e3, 1300e3)
    t = rng.uniform(-7 * 3600.0, 2.5 * 86400.0, 1024)
    rho, temp = _device_eval(msis_table, r, msis_table.earth.rotation_angle(t), t, device)
    np.testing.assert_allclose(rho, msis_table.density(r, t), rtol=1e-12)
    np.testing.assert_allclose(temp, msis_table.temperature_at(r, t), rtol=1e-12)


def test_msis_table_equals_pymsis_at_its_nodes(msis_table):
    """At a node (altitude, latitude, LST) at a slot's UT the table holds pymsis's value (float32)."""
    lat, h = math.radians(35.0), 400e3
    for slot in (1, 5):  # 03:00 on day 0 (before the epoch) and 15:00
        t = msis_table.time_t0 + slot * msis_table.time_step
        ut_h = slot * msis_table.time_step / 3600.0
        lon = math.radians(15.0 * (7.0 - ut_h))  # LST 07:00
        r = geodetic_to_ecf(np.array([[lat, lon, h]]))
        assert msis_table.density(r, t)[0] == pytest.approx(msis_table.msis_density(r, t)[0], rel=2e-6)


def test_msis_table_against_pymsis_at_random_points(msis_table):
    """Measured with this grid (10 km, 5 deg, 1 h, 3 h slots): RMS 0.3 % at 200-400 km, 0.6 % at 800
    km, worst 2.1 % (docs/environment.md). Log-linear interpolation errs by ~ dh^2 / 8 |(ln rho)''|;
    bound 1 % RMS and 4 % worst. The last slot before midnight ramps to the next day's indices, where
    pymsis steps: those 3 h are left out here."""
    rng = np.random.default_rng(5)
    lla, r = _points(rng, 3000, 150e3, 900e3)
    day = rng.integers(0, 2, 3000)
    hours = rng.uniform(0.0, 21.0, 3000)
    t = msis_table.time_t0 + day * 86400.0 + hours * 3600.0
    err = msis_table.density(r, t) / msis_table.msis_density(r, t) - 1.0
    assert np.sqrt(np.mean(err ** 2)) < 0.01
    assert np.max(np.abs(err)) < 0.04


def test_msis_days_follow_their_indices(msis_table):
    """Day 1 (F10.7 180, Ap 30) is denser at 400 km than day 0 (F10.7 150, Ap 15) at the same local
    time, and at midnight the table holds day 1's values."""
    r = geodetic_to_ecf(np.array([[0.0, 0.0, 400e3]]))
    midnight = msis_table.time_t0 + 86400.0
    day0, day1 = msis_table.density(r, midnight - 86400.0)[0], msis_table.density(r, midnight)[0]
    assert day1 > 1.2 * day0
    assert day1 == pytest.approx(msis_table.msis_density(r, midnight)[0], rel=2e-2)


def test_density_follows_the_rotating_earth(msis_table, device):
    """The density field turns with the Earth: a point fixed in ECI, read at two times through its ECF
    position, matches pymsis at the geographic (ECF) longitude, not at the inertial one (which misses
    by far more: the test would see an atmosphere left behind in ECI)."""
    rng = np.random.default_rng(6)
    _, r_eci = _points(rng, 200, 300e3, 500e3)
    for t in (3600.0, 4 * 3600.0):
        theta = float(msis_table.earth.rotation_angle(t))
        c, s = math.cos(theta), math.sin(theta)
        r_ecf = r_eci @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # Rz(-theta) r_eci
        rho, _ = _device_eval(msis_table, r_ecf, np.full(200, theta), np.full(200, t), device)
        truth = msis_table.msis_density(r_ecf, t)
        assert np.max(np.abs(rho / truth - 1.0)) < 0.04
        left_behind = msis_table.msis_density(r_eci, t)
        assert np.max(np.abs(left_behind / truth - 1.0)) > 0.2


def test_exponential_density_is_fixed_in_the_earth_frame(device):
    """The co-rotating static model: the same r_ecf gives the same density at any time and Earth angle."""
    r = geodetic_to_ecf(np.array([[0.3, 1.2, 420e3]] * 4))
    rho, _ = _device_eval(ExponentialAtmosphere(), r, np.array([0.0, 1.0, 2.0, 3.0]),
                          np.array([0.0, 1e3, 1e5, 1e7]), device)
    assert np.all(rho == rho[0])


def test_day_side_is_denser_than_night_side_at_400_km(msis_table, device):
    """Moderate activity (F10.7 150, Ap 15): the diurnal bulge near 14 h local time is well above the
    pre-dawn minimum near 04 h (NRLMSIS gives a ratio near 2 at 400 km on the equator)."""
    t = 0.0  # 06:00 UTC
    lons = np.radians(15.0 * (np.array([14.0, 4.0]) - 6.0))
    r = geodetic_to_ecf(np.stack([np.zeros(2), lons, np.full(2, 400e3)], axis=-1))
    rho, _ = _device_eval(msis_table, r, np.full(2, msis_table.earth.rotation_angle(t)), np.zeros(2), device)
    assert rho[0] > 1.5 * rho[1]


def test_sun_right_ascension_gives_msis_local_time():
    """theta + lon - ra_sun + pi is UT + lon / 15 h to 1e-10 rad after 30 days with the WGS84 rate."""
    model = MsisAtmosphere(EPOCH, f107=150, f107a=150, ap=15, altitude_min=300e3, altitude_max=320e3,
                           latitude_step=math.pi, lst_step=21600.0, time_step=86400.0)
    t = 30 * 86400.0
    angle = model.earth.rotation_angle(t) - (model.sun_ra_epoch + model.sun_ra_rate * t) + math.pi
    ut = 2.0 * math.pi * ((6 * 3600.0 + t) / 86400.0)
    assert abs(math.remainder(angle - ut, 2.0 * math.pi)) < 1e-4  # 8.5e-12 rad/s x 30 d = 2.2e-5 rad


def test_space_weather_csv(tmp_path, msis_table):
    path = tmp_path / "weather.csv"
    path.write_text("Ap,date,F107,f107a\n30,2026-03-21,180,155\n15,2026-03-20,150,150\n")
    f107, f107a, ap = read_space_weather(path, EPOCH)
    np.testing.assert_array_equal(f107, F107)
    np.testing.assert_array_equal(ap, AP)
    from_file = MsisAtmosphere.from_csv(path, EPOCH, **GRID)
    np.testing.assert_array_equal(from_file.log_rho, msis_table.log_rho)


@pytest.mark.parametrize("text, message", [
    ("date,f107,ap\n2026-03-20,150,15\n", "missing f107a"),
    ("date,f107,f107a,ap\n2026-03-20,150,150,500\n", r"weather.csv:2: column 'ap' must be in \[0, 400\]"),
    ("date,f107,f107a,ap\n2026-03-20,abc,150,15\n", "column 'f107' must be a number"),
    ("date,f107,f107a,ap\n2026-03-21,150,150,15\n", "no row for the epoch's date 2026-03-20"),
])
def test_space_weather_csv_errors(tmp_path, text, message):
    path = tmp_path / "weather.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        read_space_weather(path, EPOCH)


@pytest.mark.parametrize("kwargs, message", [
    (dict(f107=50.0), r"MsisAtmosphere.f107 \[sfu\] must be in \[60, 400\]"),
    (dict(f107a=450.0), r"MsisAtmosphere.f107a \[sfu\] must be in \[60, 400\]"),
    (dict(ap=-1.0), r"MsisAtmosphere.ap must be in \[0, 400\]"),
    (dict(ap=(10.0, 20.0, 30.0), days=2), "one value per day"),
    (dict(altitude_step=0.0), r"altitude_step \[m\] must be in \(0"),
    (dict(altitude_min=500e3, altitude_max=400e3), r"altitude_max \[m\] must be in \(500000"),
    (dict(latitude_step=-0.1), r"latitude_step \[rad\] must be in \(0"),
    (dict(lst_step=0.0), r"lst_step \[s\] must be in \(0, 86400\]"),
    (dict(time_step=1e6), r"time_step \[s\] must be in \(0, 86400\]"),
    (dict(days=0), r"days must be in \[1, 400\]"),
])
def test_msis_bad_inputs_raise(kwargs, message):
    args = dict(f107=150.0, f107a=150.0, ap=15.0) | kwargs
    with pytest.raises(ValueError, match=message):
        MsisAtmosphere(EPOCH, **args)


def test_other_bad_inputs_raise():
    with pytest.raises(TypeError, match="epoch must be a datetime"):
        MsisAtmosphere("2026-03-20", f107=150, f107a=150, ap=15)
    with pytest.raises(ValueError, match="strictly ascending"):
        ExponentialAtmosphere(bands=((0.0, 1.2, 7e3), (0.0, 1e-2, 6e3)))
    with pytest.raises(ValueError, match=r"bands\[0\].H \[m\] must be in \(0"):
        ExponentialAtmosphere(bands=((0.0, 1.2, -7e3),))
    with pytest.raises(ValueError, match=r"r_ecf must have shape"):
        ExponentialAtmosphere().density(np.zeros((4, 2)))
    with pytest.raises(TypeError, match="MsisAtmosphere.earth"):
        MsisAtmosphere(EPOCH, f107=150, f107a=150, ap=15, earth="rotating")
