"""Example: a LEO satellite raises its orbit with a finite burn, then dodges a debris object.

    python examples/leo_raise_and_avoid.py [--n 300] [--miss 2000] [--device cpu]

ECI, point-mass gravity (EGM2008 GM: the two-body model of ``avid_warp.dynamics.targeting``; ``--j2``
switches J2 on), 3DOF, no drag.

1. Raise: the satellite (500 kg, 50 kg of propellant) starts on a circular 400 km orbit (51.6 deg) and
   fires a constant 20 N thruster along the velocity (VNB frame, Isp 300 s) for 600 s from t = 600 s:
   the rocket equation gives 24.1 m/s, vis-viva a ~42 km higher semi-major axis.
2. Debris field: ``n`` debris on circular orbits about the new one (altitude +-15 km, random planes and
   phases, seeded) and one planted debris that crosses the satellite's path at ``t_tca`` [s], ``miss0`` [m]
   from it (placed on the satellite's predicted position, found by a run of the satellite alone with the
   same burn, and propagated back to t = 0 by a backward run of the same gravity).
3. Screening: the simulation screens every pair in mode "conjunction" (``conjunction_threshold``
   ``SCREEN_THRESHOLD``); ``propagate_until`` returns a "conjunction" outcome at the end of the collision
   stretch that holds the close approach, i.e. once the tca has passed. So the warning comes from a
   predictive pass: at ``t_check`` (after the raise) a copy of the simulation (every object's state now,
   same gravity and screening, its clock starting at 0) is propagated ``horizon`` s ahead; its first
   conjunction of the satellite closer than ``alert`` [m] gives the tca, the debris and the miss without
   a manoeuvre. A second copy (the satellite and that debris only, no screening) gives both states at
   the tca.
4. Avoidance: ``targeting.avoidance_burn`` (along-track, VNB, measured in the encounter plane) at
   tca - ``lead_time`` for the requested ``miss`` [m]; the separation vector it starts from is the
   simulation's own (``r_secondary`` handed over as the Kepler-propagated satellite minus the simulated
   separation), so with ``--j2`` only the burn's sensitivity is two-body. It is scheduled with
   ``sim.add_burn(ImpulsiveBurn(dv_VNB, time=t_burn, frame="VNB", isp=300))``; the real run carries on
   and its own screening reports the encounter at the new miss distance.

``run`` returns a dict with the simulation, the raise (states before and after, burn log row), the
warning (tca, debris id, miss without the burn), the avoidance burn and the miss with it.
"""

import argparse

import numpy as np

import avid_warp
from avid_warp.collision.screen import CollisionConfig
from avid_warp.constants import EGM2008_GM, WGS84_A
from avid_warp.dynamics import targeting
from avid_warp.dynamics.kepler import propagate
from avid_warp.propulsion import FiniteBurn, ImpulsiveBurn, ThrustProfile

SAT_MASS, SAT_PROPELLANT = 500.0, 50.0
"""Satellite wet mass and propellant [kg]."""
THRUST, ISP, T_RAISE, RAISE_LENGTH = 20.0, 300.0, 600.0, 600.0
"""Raise: thrust [N], specific impulse [s], start [s] and length [s] of the constant-thrust burn."""
ALT0, INCLINATION = 400e3, np.radians(51.6)
"""Initial circular orbit: altitude above the WGS84 equatorial radius [m], inclination [rad]."""
SCREEN_THRESHOLD = 5000.0
"""Conjunction threshold of the screening [m] (larger than any requested miss: the run reports the miss)."""
INTERVAL = 10.0
"""Collision interval of the screening [s]."""


def raise_profile():
    """Constant thrust ``THRUST`` [N] for ``RAISE_LENGTH`` [s] (the mass flow from the burn's Isp)."""
    return ThrustProfile([0.0, RAISE_LENGTH], thrust=[THRUST, THRUST], name="raise")


def initial_state():
    """(r, v) [m, m/s] ECI of the circular orbit at ALT0, INCLINATION, at the ascending node."""
    r = WGS84_A + ALT0
    speed = np.sqrt(EGM2008_GM / r)
    return np.array([r, 0.0, 0.0]), speed * np.array([0.0, np.cos(INCLINATION), np.sin(INCLINATION)])


def _gravity(j2):
    return avid_warp.GravityModel.zonal(2) if j2 else avid_warp.GravityModel.point_mass()


def _satellite_alone(t_end, j2, device):
    """The satellite's ECI (r, v) at ``t_end`` [s] on its own (same burn, no screening)."""
    sim = avid_warp.Simulation("ECI", _gravity(j2), device=device, attitude=False)
    r0, v0 = initial_state()
    sim.add(avid_warp.Body("sat", SAT_MASS, shape=avid_warp.Sphere(1.0)), r=r0, v=v0, propellant=SAT_PROPELLANT)
    sim.add_burn([0], FiniteBurn(raise_profile(), T_RAISE, direction=(1.0, 0.0, 0.0), frame="VNB", isp=ISP))
    while sim.propagate_until(t_end).kind != "time_limit":
        pass
    s = sim.state()
    return s["r"][0], s["v"][0]


def planted_debris(t_tca, miss0, j2, device, crossing=np.radians(70.0)):
    """ECI (r, v) at t = 0 of a debris that passes ``miss0`` [m] from the satellite at ``t_tca`` [s] (radially
    outward, normal to the relative velocity), on a plane turned by ``crossing`` [rad] about the radius."""
    r_s, v_s = _satellite_alone(t_tca, j2, device)
    u = r_s / np.linalg.norm(r_s)
    c, s = np.cos(crossing), np.sin(crossing)
    v_d = c * v_s + s * np.cross(u, v_s) + (1.0 - c) * np.dot(u, v_s) * u  # Rodrigues: v_s turned about u
    w = v_d - v_s
    e = u - np.dot(u, w) / np.dot(w, w) * w
    r_d = r_s + miss0 * e / np.linalg.norm(e)
    back = avid_warp.Simulation("ECI", _gravity(j2), device=device, attitude=False)
    back.add(avid_warp.Body("planted", 10.0, shape=avid_warp.Sphere(0.3)), r=r_d, v=v_d)
    back.run(-t_tca)
    s = back.state()
    return s["r"][0], s["v"][0]


def debris_field(n, altitude, seed):
    """ECI (r, v) (n, 3) of circular orbits at ``altitude`` +- 15 km [m], random planes and phases."""
    rng = np.random.default_rng(seed)
    radius = WGS84_A + altitude + rng.uniform(-15e3, 15e3, n)
    inc = np.arccos(rng.uniform(-1.0, 1.0, n))
    raan, u = rng.uniform(0.0, 2 * np.pi, (2, n))
    node = np.stack([np.cos(raan), np.sin(raan), np.zeros(n)], 1)
    normal = np.stack([np.sin(raan) * np.sin(inc), -np.cos(raan) * np.sin(inc), np.cos(inc)], 1)
    along = np.cross(normal, node)
    r = radius[:, None] * (np.cos(u)[:, None] * node + np.sin(u)[:, None] * along)
    v = np.sqrt(EGM2008_GM / radius)[:, None] * (-np.sin(u)[:, None] * node + np.cos(u)[:, None] * along)
    return r, v


def _screened(j2, device, threshold):
    config = CollisionConfig(interval=INTERVAL, mode="conjunction", conjunction_threshold=threshold)
    return avid_warp.Simulation("ECI", _gravity(j2), device=device, attitude=False, collisions=config)


def _copy(sim, ids, *, screened, j2, device):
    """A new simulation (clock at 0) with objects ``ids`` of ``sim`` in their current state (point bodies
    of their current mass: only gravity acts once the raise is over)."""
    copy = _screened(j2, device, SCREEN_THRESHOLD) if screened else avid_warp.Simulation(
        "ECI", _gravity(j2), device=device, attitude=False)
    s, mass = sim.state(), sim.population.numpy("obj_mass")
    for i in ids:
        copy.add(avid_warp.Body(sim.population.name(i), float(mass[i]), shape=avid_warp.Sphere(0.3)),
                 r=s["r"][i], v=s["v"][i])
    return copy


def _sat_rows(rows, sat):
    """Conjunction rows of the satellite (any order of the pair)."""
    return rows[(rows["id_a"] == sat) | (rows["id_b"] == sat)]


def _predict(sim, sat, horizon, alert, j2, device):
    """Predictive pass: the first conjunction of ``sat`` closer than ``alert`` [m] within ``horizon`` [s]
    from now; returns None or a dict (tca [s] of ``sim``'s clock, debris id, miss [m], row)."""
    copy = _copy(sim, range(sim.population.obj_count), screened=True, j2=j2, device=device)
    while (outcome := copy.propagate_until(horizon)).kind != "time_limit":
        if outcome.kind != "conjunction":
            continue
        rows = _sat_rows(outcome.detail["rows"], sat)
        rows = rows[rows["miss"] < alert]
        if rows.size:
            row = rows[np.argmin(rows["time"])]
            other = int(row["id_b"] if row["id_a"] == sat else row["id_a"])
            return {"tca": sim.t + float(row["time"]), "debris": other, "miss": float(row["miss"]), "row": row}
    return None


def plan_avoidance(sim, sat, warning, miss, lead_time, j2, device):
    """``targeting.avoidance_burn`` from the satellite's state now to the warning's tca (along-track, VNB,
    encounter plane), on the simulated separation at the tca; returns the AvoidanceBurn and the burn time [s]."""
    dt = warning["tca"] - sim.t
    pair = _copy(sim, [sat, warning["debris"]], screened=False, j2=j2, device=device)
    pair.propagate_until(dt)
    s = pair.state()
    d_r, d_v = s["r"][0] - s["r"][1], s["v"][0] - s["v"][1]  # satellite - debris at the tca
    now = sim.state()
    r_k, v_k = propagate(now["r"][sat], now["v"][sat], dt)  # the two-body satellite at the tca
    burn = targeting.avoidance_burn(now["r"][sat], now["v"][sat], r_k - d_r, dt, lead_time, miss, frame="VNB",
                                    v_secondary_at_tca_eci=v_k - d_v)
    return burn, sim.t + burn.t_offset


def run(n=300, *, miss=2000.0, miss0=150.0, alert=1000.0, t_check=1500.0, t_tca=6000.0, lead_time=2700.0,
        t_end=6300.0, j2=False, device=None, seed=3):
    """The raise, the warning at ``t_check`` [s] (look-ahead to ``t_end``), the avoidance burn for ``miss``
    [m] at tca - ``lead_time``, on to ``t_end`` [s]. Returns a dict: sim, sat (its index), state0 and
    state_raised (ECI r, v at 0 and ``t_check``), raise_log (the burn log row of the raise), warning (see
    ``_predict``), avoidance (``AvoidanceBurn``), t_burn [s], miss_without [m] (the look-ahead's), miss_with
    [m] (the run's own conjunction row; None if the encounter left the threshold), sat_rows (every
    conjunction row of the satellite in the run), burn_log."""
    sim = _screened(j2, device, SCREEN_THRESHOLD)
    r0, v0 = initial_state()
    sat = sim.add(avid_warp.Body("sat", SAT_MASS, shape=avid_warp.Sphere(1.0)), r=r0, v=v0, propellant=SAT_PROPELLANT)
    sim.add_burn([sat], FiniteBurn(raise_profile(), T_RAISE, direction=(1.0, 0.0, 0.0), frame="VNB", isp=ISP))
    r_p, v_p = planted_debris(t_tca, miss0, j2, device)
    a_new = 1.0 / (2.0 / np.linalg.norm(r_p) - np.dot(v_p, v_p) / EGM2008_GM)
    r_f, v_f = debris_field(n, a_new - WGS84_A, seed)
    sim.add(avid_warp.Body("planted", 10.0, shape=avid_warp.Sphere(0.3)), r=r_p, v=v_p)
    if n:
        sim.add_many(avid_warp.Body("debris", 10.0, shape=avid_warp.Sphere(0.3)), r=r_f, v=v_f)
    rows = []
    while (outcome := sim.propagate_until(t_check)).kind != "time_limit":
        if outcome.kind == "conjunction":
            rows.append(_sat_rows(outcome.detail["rows"], sat))
    state_raised = {k: sim.state()[k][sat] for k in ("r", "v")}
    warning = _predict(sim, sat, t_end - t_check, alert, j2, device)
    out = {"sim": sim, "sat": sat, "state0": {"r": r0, "v": v0}, "state_raised": state_raised,
           "raise_log": {k: v[0] for k, v in sim.burn_log().items()}, "warning": warning, "avoidance": None,
           "t_burn": None, "miss_without": None if warning is None else warning["miss"], "miss_with": None}
    if warning is not None:
        burn, t_burn = plan_avoidance(sim, sat, warning, miss, lead_time, j2, device)
        sim.add_burn([sat], ImpulsiveBurn(burn.dv_local, time=t_burn, frame="VNB", isp=ISP))
        out.update(avoidance=burn, t_burn=t_burn)
    while (outcome := sim.propagate_until(t_end)).kind != "time_limit":
        if outcome.kind == "conjunction":
            rows.append(_sat_rows(outcome.detail["rows"], sat))
    rows = np.concatenate(rows) if rows else sim.conjunction_rows[:0]
    out["sat_rows"] = rows
    if warning is not None:
        mine = rows[(rows["id_a"] == warning["debris"]) | (rows["id_b"] == warning["debris"])]
        mine = mine[np.abs(mine["time"] - warning["tca"]) < 600.0]
        out["miss_with"] = float(mine["miss"].min()) if mine.size else None
    out["burn_log"] = sim.burn_log()
    return out


def semi_major_axis(r, v, mu=EGM2008_GM):
    """Two-body semi-major axis [m] of the ECI state (vis-viva)."""
    return 1.0 / (2.0 / np.linalg.norm(r) - np.dot(v, v) / mu)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=300, help="number of background debris")
    parser.add_argument("--miss", type=float, default=2000.0, help="miss distance wanted [m]")
    parser.add_argument("--j2", action="store_true", help="J2 gravity instead of the point mass")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    args = parser.parse_args(argv)
    data = run(args.n, miss=args.miss, j2=args.j2, device=args.device)
    a0 = semi_major_axis(data["state0"]["r"], data["state0"]["v"])
    a1 = semi_major_axis(data["state_raised"]["r"], data["state_raised"]["v"])
    log = data["raise_log"]
    print(f"raise: {log['propellant']:.3f} kg, delta-v {log['delta_v']:.3f} m/s, semi-major axis "
          f"{(a0 - WGS84_A) / 1e3:.2f} -> {(a1 - WGS84_A) / 1e3:.2f} km (above the equatorial radius)")
    w = data["warning"]
    if w is None:
        print("no conjunction of the satellite closer than the alert distance")
        return data
    b = data["avoidance"]
    print(f"warning: debris {w['debris']} at tca {w['tca']:.1f} s, miss {w['miss']:.1f} m without a manoeuvre")
    print(f"avoidance burn at t = {data['t_burn']:.1f} s: dv VNB {np.round(b.dv_local, 4).tolist()} m/s "
          f"(|dv| {np.linalg.norm(b.dv_local):.4f} m/s), two-body miss {b.miss_after:.1f} m")
    miss_with = data["miss_with"]
    print(f"miss with the burn: {miss_with:.1f} m (asked {args.miss:g} m)" if miss_with is not None else
          "miss with the burn: beyond the screening threshold")
    log = data["burn_log"]
    for k in range(len(log["burn"])):
        print(f"burn {log['burn'][k]} ({log['kind'][k]}): t {log['t_start'][k]:.1f}..{log['t_end'][k]:.1f} s, "
              f"propellant {log['propellant'][k]:.4f} kg, delta-v {log['delta_v'][k]:.4f} m/s, mass "
              f"{log['mass_before'][k]:.3f} -> {log['mass_after'][k]:.3f} kg")
    return data


if __name__ == "__main__":
    main()
