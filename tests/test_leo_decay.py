"""examples/leo_decay.py: the lifetime of a circular orbit decaying under drag, from the example's model
(the package's drag kernel, DOP853, the re-entry floor and ``sim.ends``), against the orbit-averaged decay
equation of a near-circular orbit integrated here with ``scipy.integrate.solve_ivp``:

    da/dt = -rho(a - R) B sqrt(mu a) (1 - omega a^(3/2) / sqrt(mu))^2,   B = Cd A / m,

the last factor the co-rotating atmosphere seen from a prograde equatorial orbit (|v - omega x r| =
v - omega a), rho Vallado's Table 8-4 written out here from its rows, R the equatorial radius (on the
equator the geodetic height is r - R). Also: the outputs (data file, lifetime plot next to it) and the
message without matplotlib."""

import importlib.util
import math
import os
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from avid_warp import Earth, GravityModel
from avid_warp.constants import WGS84_A
from avid_warp.environment import VALLADO_TABLE_8_4

DAY = 86400.0
CD = 2.2


def example(name):
    """The module ``examples/<name>.py``."""
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"example_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _rho(h):
    """Vallado Table 8-4 at geodetic height h [m] (the band whose base is at or below h)."""
    rows = np.array(VALLADO_TABLE_8_4) * [1e3, 1.0, 1e3]
    k = max(int(np.searchsorted(rows[:, 0], h, side="right")) - 1, 0)
    h0, rho0, scale = rows[k]
    return rho0 * math.exp(-(h - h0) / scale)


def _scipy_lifetime(altitude, area_to_mass, floor):
    """Time [s] for a to fall from WGS84_A + altitude to WGS84_A + floor under the averaged equation."""
    mu, omega = GravityModel.point_mass().mu, Earth().omega
    b = CD * area_to_mass

    def rate(t, y):
        a = y[0]
        return [-_rho(a - WGS84_A) * b * math.sqrt(mu * a) * (1.0 - omega * a**1.5 / math.sqrt(mu)) ** 2]

    def landed(t, y):
        return y[0] - (WGS84_A + floor)

    landed.terminal = True
    sol = solve_ivp(rate, (0.0, 400 * DAY), [WGS84_A + altitude], method="DOP853", rtol=1e-10, atol=1e-3,
                    events=landed, max_step=600.0)
    assert sol.status == 1, "the scipy orbit did not reach the floor"
    return float(sol.t_events[0][0])


def test_leo_decay_lifetime_matches_the_averaged_decay_equation():
    leo_decay = example("leo_decay")
    ams = [0.05, 0.1]  # two objects at 300 km: B = 0.11 and 0.22 m^2/kg
    objects = {"altitude": [300e3, 300e3], "area_to_mass": ams, "inclination": [0.0, 0.0],
               "eccentricity": [0.0, 0.0], "raan": [0.0, 0.0], "argp": [0.0, 0.0], "nu": [0.0, 1.0]}
    data = leo_decay.run(days=20.0, degree=0, device="cpu", objects=objects, cd=CD)
    life = data["lifetime"]
    assert np.all(np.isfinite(life)), life
    expected = np.array([_scipy_lifetime(300e3, am, leo_decay.REENTRY_ALTITUDE) for am in ams])
    # the averaged equation holds while the decay per orbit is small against the scale height; in the last
    # orbits (< 150 km) it is not, but they are ~1 % of the lifetime: measured agreement 0.3 % (B = 0.11) and
    # 0.7 % (B = 0.22); leaving out the co-rotation factor would move the lifetime by 13 %
    np.testing.assert_allclose(life, expected, rtol=0.02)
    assert 2 * DAY < expected[0] < 10 * DAY  # days, not hours or years: the drag really is what ends it
    assert life[0] / life[1] == pytest.approx(2.0, rel=0.02)  # lifetime ~ 1/B
    stats = leo_decay.statistics(data)
    assert stats["reentered"] == 2 and stats["median"] == pytest.approx(np.median(life) / DAY)


def test_leo_decay_writes_data_and_the_lifetime_plot_next_to_it(tmp_path, capsys):
    leo_decay = example("leo_decay")
    out = tmp_path / "decay.npz"
    data = leo_decay.main(["--n", "30", "--days", "2", "--device", "cpu", "--out", str(out)])
    text = capsys.readouterr().out
    assert f"wrote {out} and {tmp_path / 'decay_lifetimes.png'}" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["decay.npz", "decay_lifetimes.png"]
    with np.load(out) as f:
        np.testing.assert_array_equal(f["lifetime"], data["lifetime"])
        np.testing.assert_array_equal(f["area_to_mass"], data["area_to_mass"])
    with open(tmp_path / "decay_lifetimes.png", "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    life = data["lifetime"]
    done = np.isfinite(life)
    assert 0 < done.sum() < life.size  # the high-A/m, low objects re-enter within 2 days, others do not
    assert np.all((life[done] > 0.0) & (life[done] <= 2 * DAY))
    # the ones still up are, on average, higher and denser (lower A/m) than those that came down
    assert np.median(data["altitude"][~done] / data["area_to_mass"][~done]) > \
        np.median(data["altitude"][done] / data["area_to_mass"][done])


def test_leo_decay_without_matplotlib_says_what_to_install(tmp_path, monkeypatch):
    leo_decay = example("leo_decay")
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises ImportError
    with pytest.raises(SystemExit, match=r"matplotlib, which is not installed: pip install matplotlib"):
        leo_decay.main(["--n", "2", "--days", "0.01", "--device", "cpu", "--out", str(tmp_path / "x.npz")])
    assert list(tmp_path.iterdir()) == []  # refused before the run: nothing written
