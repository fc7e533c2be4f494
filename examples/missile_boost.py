"""Example: a two-stage missile boosts on a solid-motor thrust curve, coasts and drops its booster.

    python examples/missile_boost.py [--duration 600] [--pitch-rate 0.8] [--device cpu]

Frame: ECF over the rotating WGS84 Earth (the launch pad is at rest there), gravity J2 (EGM2008), 6DOF,
no atmosphere (drag and nozzle back-pressure losses are left out: a vacuum boost).

- Vehicle: a booster (cylinder, 1400 kg dry) carrying the motor's propellant (``assets/thrust/
  boost_motor.csv``: time [s], thrust [N], mass_flow [kg/s]; a made-up but consistent curve, Isp
  250-265 s, 9151 kg, 62 s) with a re-entry vehicle (cone, 600 kg) on top. ``Simulation.add(...,
  propellant=)`` makes the mass and the inertia follow the motor (dry inertia: the booster-plus-RV
  stack's own); the centre of mass is taken fixed as the propellant burns (the package's model).
- Boost: the thrust is body-fixed along the stack axis (body z) from t = 0. Pitch programme: the
  body leaves the pad pitched at ``elevation_deg`` towards ``azimuth_deg`` and turns at a constant
  inertial pitch rate (its initial body rate about body y, no torque): the thrust direction sweeps
  down linearly in inertial space (an open-loop stand-in for a gravity turn; without attitude control
  the body keeps turning after burnout).
- Separation: a "separation" event ``t_sep`` [s] splits the burnt-out stack into the booster and the
  RV (the children add up to the dry stack: mass, centre of mass, inertia) with an internal spring
  impulse along the axis (RV forward, booster back): momentum and angular momentum are kept.
- Coast to apogee and on to re-entry (each part is removed where it reaches the ellipsoid).

``run`` returns a dict with the simulation, the trajectory (ECF) and the burnout, separation and
apogee figures; ``main`` prints them.
"""

import argparse

import numpy as np

import avid_warp
from avid_warp import asset_path, coords
from avid_warp.attitude import matrix_to_quat
from avid_warp.events import EventLayer
from avid_warp.events.separation import ChildPose, Impulse, composite_body
from avid_warp.propulsion import FiniteBurn, ThrustProfile

MOTOR = "thrust/boost_motor.csv"
SITE_DEG = (34.6, -120.6, 10.0)
"""Launch site: geodetic lat [deg], lon [deg], h [m] (10 m above the ellipsoid: above the re-entry floor)."""
BOOSTER_DRY = 1400.0
"""Booster dry mass [kg] (case, nozzle, interstage)."""
RV_MASS = 600.0
"""Re-entry vehicle mass [kg]."""
SPRING_IMPULSE = 1500.0
"""Separation spring impulse [N s] along the stack axis (RV +, booster -: about 3 m/s apart)."""


def motor():
    """The booster's ``ThrustProfile`` (thrust and mass flow from the shipped CSV)."""
    return ThrustProfile.from_csv(asset_path(MOTOR), name="boost_motor")


def vehicle(propellant):
    """(wet stack Body, dry stack Body, children ChildPose [booster, RV] in the dry stack's body frame)."""
    shape_b, shape_rv = avid_warp.Cylinder(0.65, 8.0), avid_warp.Cone(0.65, 2.2)
    rv = avid_warp.Body("rv", RV_MASS, shape=shape_rv)
    on_top = np.array([0.0, 0.0, 4.0 + 0.55])  # the cone's centre of mass a quarter of its height up
    wet, _ = composite_body("missile", [ChildPose(avid_warp.Body("booster", BOOSTER_DRY + propellant, shape=shape_b),
                                                  np.zeros(3)), ChildPose(rv, on_top)])
    dry, children = composite_body("missile", [ChildPose(avid_warp.Body("booster", BOOSTER_DRY, shape=shape_b),
                                                         np.zeros(3)), ChildPose(rv, on_top)])
    return wet, dry, children


def launch_attitude(site_lla, elevation, azimuth):
    """(q body -> ECF, nose ECF, pitch axis ECF): body z the nose at ``elevation`` [rad] above the horizon
    towards ``azimuth`` [rad] (from north, clockwise), body y the pitch axis (up x horizontal direction),
    so a positive body-y rate turns the nose down towards the horizontal direction."""
    east, north, up = coords.cartesian.enu_axes(site_lla[0], site_lla[1]).T
    horizontal = np.sin(azimuth) * east + np.cos(azimuth) * north
    nose = np.cos(elevation) * horizontal + np.sin(elevation) * up
    pitch_axis = np.cross(up, horizontal)
    rot = np.column_stack([np.cross(pitch_axis, nose), pitch_axis, nose])  # body axes in ECF
    return matrix_to_quat(rot), nose, pitch_axis


def run(duration=600.0, *, elevation_deg=85.0, azimuth_deg=90.0, pitch_rate_deg=0.8, t_sep=None, device=None,
        record_every=2.0, seed=5):
    """Boost, coast, separation at ``t_sep`` [s] (default: 5 s after burnout, at least the burnout), for
    ``duration`` [s].

    Returns a dict: sim, traj (ECF, from max(burnout, t_sep) every ~``record_every`` s; None if ``duration``
    ends before), profile, burnout (t [s], speed_eci [m/s],
    speed_ecf [m/s], altitude [m], flight-path angle [deg] of the inertial velocity), separation (the
    parent's mass [kg], r, v (ECF) at t_sep and the children's masses, r, v just after), apogee per part
    (altitude [m] and time [s] from the samples), burn_log, and the initial state (r0_ecf, q0, omega0)."""
    profile = motor()
    propellant = float(profile.cumulative(None)[-1])
    t_burnout = profile.duration
    t_sep = t_burnout + 5.0 if t_sep is None else float(t_sep)
    if t_sep < t_burnout:
        raise ValueError(f"t_sep must be >= the burnout time {t_burnout:g} s (the stack separates burnt out), "
                         f"got {t_sep!r}")
    wet, dry, children = vehicle(propellant)
    site = np.array([np.radians(SITE_DEG[0]), np.radians(SITE_DEG[1]), SITE_DEG[2]])
    r0 = coords.geodetic_to_ecf(site)
    q0, _, _ = launch_attitude(site, np.radians(elevation_deg), np.radians(azimuth_deg))
    omega0 = np.array([0.0, np.radians(pitch_rate_deg), 0.0])
    events = EventLayer(seed=seed)
    sim = avid_warp.Simulation("ECF", avid_warp.GravityModel.zonal(2), device=device, events=events)
    parent = sim.add(wet, r=r0, v=np.zeros(3), q=q0, omega=omega0, suborbital=True, propellant=propellant,
                     dry_inertia=dry.inertia)
    sim.add_burn([parent], FiniteBurn(profile, start=0.0, direction=(0.0, 0.0, 1.0), frame="body"))
    axis = children[1].r_parent - children[0].r_parent
    mid = 0.5 * (children[0].r_parent + children[1].r_parent)
    events.schedule(t_sep, "separation", [parent], children=children,
                    impulses=[Impulse(1, 0, mid, SPRING_IMPULSE * axis / np.linalg.norm(axis))])
    out = {"sim": sim, "profile": profile, "r0_ecf": r0, "q0": q0, "omega0": omega0, "separation": None, "traj": None}
    while sim.propagate_until(min(t_burnout, duration)).kind != "time_limit":
        pass
    out["burnout"] = _burnout(sim, parent)
    if duration >= t_sep:
        while sim.propagate_until(t_sep).kind != "time_limit":
            pass  # the separation event is applied at t_sep
        out["separation"] = _separation(sim, parent)
    if duration > sim.t:
        n_out = max(1, int(round((duration - sim.t) / record_every)))
        out["traj"] = sim.run(duration - sim.t, record_every=(duration - sim.t) / n_out)
    out.update(apogee=_apogees(sim, out["traj"]), burn_log=sim.burn_log())
    return out


def _burnout(sim, i):
    s = sim.state()
    r, v = s["r"][i], s["v"][i]
    w = np.array([0.0, 0.0, sim.earth.omega])
    v_in = v + np.cross(w, r)  # inertial velocity in ECF axes
    lla = coords.ecf_to_geodetic(r)
    gamma = np.degrees(np.arcsin(np.dot(r, v_in) / (np.linalg.norm(r) * np.linalg.norm(v_in))))
    return {"t": sim.t, "r_ecf": r, "v_ecf": v, "speed_eci": float(np.linalg.norm(v_in)),
            "speed_ecf": float(np.linalg.norm(v)), "altitude": float(lla[2]), "flight_path_deg": float(gamma),
            "mass": float(sim.population.numpy("obj_mass")[i])}


def _separation(sim, parent):
    """At the separation time: the parent's last state (kept on the device after its removal) and its
    children's first (ECF): masses [kg], r [m], v [m/s], q, omega [rad/s] inertial in body axes, inertia."""
    pop = sim.population
    if pop.obj_count < 3:
        return None
    cols = {k: pop.numpy("obj_" + k) for k in ("mass", "r", "v", "q", "omega", "inertia")}
    kids = [k for k in range(pop.obj_count) if k != parent][:2]
    out = {"t": sim.t, "children": kids, "names": [pop.name(k) for k in kids]}
    for k, col in cols.items():
        out["parent_" + k] = col[parent]
        out["children_" + k] = col[kids]
    return out


def _apogees(sim, traj):
    """{name: (altitude [m], time [s])} of each part's highest sample (the split stack left out)."""
    if traj is None:
        return {}
    out = {}
    removed = set(int(i) for i, why in zip(sim.ends["id"], sim.ends["reason"]) if why == "separation")
    for i in range(traj.position.shape[1]):
        if i in removed:
            continue  # the stack before the split: its apogee is its last sample
        alive = np.all(np.isfinite(traj.position[:, i]), axis=1)
        if not alive.any():
            continue
        alt = np.full(traj.t.size, -np.inf)
        alt[alive] = coords.ecf_to_geodetic(traj.position[alive, i])[:, 2]
        k = int(np.argmax(alt))
        out[sim.population.name(i)] = (float(alt[k]), float(traj.t[k]))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="simulated time [s] (a multiple of 2 s)")
    parser.add_argument("--elevation", type=float, default=85.0, help="launch elevation [deg]")
    parser.add_argument("--pitch-rate", type=float, default=0.8, help="constant pitch rate [deg/s]")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    args = parser.parse_args(argv)
    data = run(args.duration, elevation_deg=args.elevation, pitch_rate_deg=args.pitch_rate, device=args.device)
    b, log = data["burnout"], data["burn_log"]
    print(f"burnout t = {b['t']:.1f} s: altitude {b['altitude'] / 1e3:.1f} km, speed {b['speed_eci']:.1f} m/s "
          f"inertial ({b['speed_ecf']:.1f} m/s Earth-relative), flight-path angle {b['flight_path_deg']:.1f} deg, "
          f"mass {b['mass']:.1f} kg")
    for k in range(len(log["burn"])):
        print(f"burn {log['burn'][k]}: {log['propellant'][k]:.1f} kg of propellant, "
              f"delta-v {log['delta_v'][k]:.1f} m/s "
              f"over [{log['t_start'][k]:g}, {log['t_end'][k]:g}] s")
    sep = data["separation"]
    label = dict(zip(sep["names"], ("booster", "RV"))) if sep else {}
    for name, (alt, t) in data["apogee"].items():
        print(f"{name:>14} ({label.get(name, 'stack')}): apogee {alt / 1e3:.1f} km at t = {t:.0f} s")
    ends = data["sim"].ends
    for i, t, why in zip(ends["id"], ends["time"], ends["reason"]):
        print(f"{data['sim'].population.name(int(i)):>14}: {why} at t = {t:.1f} s")
    return data


if __name__ == "__main__":
    main()
