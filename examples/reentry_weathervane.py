"""Example: a sphere-cone re-entry body weathervanes: tabulated CD/CL over Mach and angle of attack, a
centre of pressure behind the centre of mass, 6DOF through the exponential atmosphere.

    python examples/reentry_weathervane.py [--duration 45] [--alpha0 20] [--device cpu]
    python examples/reentry_weathervane.py --write-table assets/aero/sphere_cone_newtonian.csv

The body starts at 120 km, 7 km/s, 15 deg below the horizon, its nose 20 deg off the relative wind and
no body rate. As the dynamic pressure q grows, the aerodynamic moment turns the nose into the wind:
the angle of attack oscillates about zero ever faster, its amplitude falling as q^(-1/4) (a slowly
varying undamped oscillator keeps E / omega; Allen 1957, NACA TN 4048, without damping derivatives),
then faster where the lift bends the path. ``run`` returns (sim, trajectory, alpha [rad], beta [rad]).

The coefficient table (assets/aero/sphere_cone_newtonian.csv) is written by ``write_table``: modified
Newtonian flow, C_p = C_p,max(M) sin^2(delta) on the surface facing the flow (delta its inclination to
the flow), 0 in its shadow, C_p,max from Rayleigh's pitot formula (gamma 1.4) behind the normal shock,
integrated over the nose cap, the cone and the base (``newtonian_coefficients``). No skin friction, no
base pressure, no real-gas effects; Mach below 1.5 is clamped (the example stops well above it).
"""

import argparse
import math
import os
import time

import numpy as np

import avid_warp
from avid_warp.attitude import matrix_to_quat, rotate_inv
from avid_warp.constants import WGS84_A
from avid_warp.environment import Aero, AeroTable, ExponentialAtmosphere

HERE = os.path.dirname(os.path.abspath(__file__))
TABLE = os.path.join(HERE, "..", "assets", "aero", "sphere_cone_newtonian.csv")
NOSE_RADIUS, BASE_RADIUS, HALF_ANGLE = 0.1, 0.4, math.radians(10.0)  # [m], [m], [rad]
MACH_NODES = (1.5, 2.0, 3.0, 5.0, 10.0, 20.0, 30.0)
ALPHA_NODES_DEG = tuple(range(-180, -20, 5)) + tuple(range(-20, 21, 2)) + tuple(range(25, 181, 5))
MASS, INERTIA = 250.0, (8.0, 45.0, 45.0)  # [kg], principal [kg m^2] (assumed: a ballasted shell)
COM_FRACTION = 0.55  # centre of mass behind the nose tip, fraction of the length (ballast forward)


def pitot_cp_max(mach, gamma=1.4):
    """Stagnation pressure coefficient behind a normal shock (Rayleigh's pitot formula), Mach >= 1."""
    m2 = np.asarray(mach, dtype=np.float64) ** 2
    p02 = ((gamma + 1.0) ** 2 * m2 / (4.0 * gamma * m2 - 2.0 * (gamma - 1.0))) ** (gamma / (gamma - 1.0)) \
        * (1.0 - gamma + 2.0 * gamma * m2) / (gamma + 1.0)
    return (p02 - 1.0) / (0.5 * gamma * m2)


def sphere_cone_panels(rn=NOSE_RADIUS, rb=BASE_RADIUS, half_angle=HALF_ANGLE, n_psi=360, n_cap=120, n_cone=240):
    """(outward normals (K, 3), centres (K, 3) [m], areas (K,) [m^2], length [m]) of midpoint panels of a
    sphere-cone, body axes with x forward and the nose tip at the origin (nose cap, cone, flat base)."""
    psi = (np.arange(n_psi) + 0.5) * 2.0 * math.pi / n_psi
    dpsi = 2.0 * math.pi / n_psi
    phi_t = 0.5 * math.pi - half_angle  # the cap ends where it is tangent to the cone
    phi, p = np.meshgrid((np.arange(n_cap) + 0.5) * phi_t / n_cap, psi, indexing="ij")
    n_cap_ = np.stack([np.cos(phi), np.sin(phi) * np.cos(p), np.sin(phi) * np.sin(p)], -1).reshape(-1, 3)
    a_cap = (rn ** 2 * np.sin(phi) * phi_t / n_cap * dpsi).reshape(-1)
    x_t, r_t = -rn + rn * math.sin(half_angle), rn * math.cos(half_angle)
    x_b = x_t - (rb - r_t) / math.tan(half_angle)
    x, p = np.meshgrid(x_t + (np.arange(n_cone) + 0.5) * (x_b - x_t) / n_cone, psi, indexing="ij")
    r = r_t + (x_t - x) * math.tan(half_angle)
    n_cone_ = np.stack([np.full_like(x, math.sin(half_angle)), math.cos(half_angle) * np.cos(p),
                        math.cos(half_angle) * np.sin(p)], -1).reshape(-1, 3)
    a_cone = (r * dpsi * (x_t - x_b) / n_cone / math.cos(half_angle)).reshape(-1)
    normals = np.vstack([n_cap_, n_cone_, [[-1.0, 0.0, 0.0]]])
    centres = np.vstack([np.array([-rn, 0.0, 0.0]) + rn * n_cap_, np.stack([x, r * np.cos(p), r * np.sin(p)], -1)
                         .reshape(-1, 3), [[x_b, 0.0, 0.0]]])
    return normals, centres, np.concatenate([a_cap, a_cone, [math.pi * rb ** 2]]), -x_b


def newtonian_coefficients(alpha, cp_max=2.0, panels=None):
    """(CD, CL, x_cp [m]) at angle of attack ``alpha`` [rad] (sideslip 0), reference area pi rb^2:
    F = -q sum C_p n dA with C_p = cp_max max(n . V_hat, 0)^2; x_cp = -M_y / F_z about the nose tip."""
    normals, centres, areas, _ = sphere_cone_panels() if panels is None else panels
    v_hat = np.array([math.cos(alpha), 0.0, math.sin(alpha)])
    cp = cp_max * np.clip(normals @ v_hat, 0.0, None) ** 2
    dforce = -(cp * areas)[:, None] * normals
    force = dforce.sum(0) / (math.pi * BASE_RADIUS ** 2)
    moment_y = np.cross(centres, dforce).sum(0)[1] / (math.pi * BASE_RADIUS ** 2)
    cd = -force @ v_hat
    cl = force @ np.array([math.sin(alpha), 0.0, -math.cos(alpha)])
    return cd, cl, (-moment_y / force[2] if abs(force[2]) > 1e-12 else math.nan)


def write_table(path=TABLE):
    """Write the CSV table of CD, CL over (Mach, alpha) with its assumptions in the header."""
    panels = sphere_cone_panels()
    length = panels[3]
    x_cp = newtonian_coefficients(math.radians(4.0), panels=panels)[2]
    newton = {a: newtonian_coefficients(math.radians(a), panels=panels)[:2] for a in ALPHA_NODES_DEG}
    lines = [
        "# Sphere-cone re-entry body: nose radius 0.1 m, base radius 0.4 m, half-angle 10 deg, length "
        f"{length:.4f} m; reference area pi 0.4^2 = {math.pi * 0.16:.6f} m^2, sideslip 0.",
        "# Source: modified Newtonian flow, Cp = Cp_max(M) sin^2(delta) on panels facing the flow, 0 in shadow;",
        "# Cp_max from Rayleigh's pitot formula (gamma 1.4) behind the normal shock; midpoint-rule integration",
        "# over nose cap, cone and base (examples/reentry_weathervane.py newtonian_coefficients; CD(0) within",
        "# 2e-5 of the closed form Cp_max [sin^2 tc (1 - (rn/rb)^2 cos^2 tc) + (rn/rb)^2 (1 - sin^4 tc) / 2]).",
        "# No skin friction, base pressure or real-gas effects. Newtonian centre of pressure for |alpha| < 10 deg:",
        f"# {-x_cp:.4f} m behind the nose tip ({-x_cp / length:.4f} of the length).",
        "mach [-],alpha [deg],CD [-],CL [-]",
    ]
    for mach in MACH_NODES:
        scale = float(pitot_cp_max(mach)) / 2.0
        for a in ALPHA_NODES_DEG:
            cd, cl = newton[a]
            lines.append(f"{mach:g},{a:g},{round(scale * cd, 6) + 0.0:.6f},{round(scale * cl, 6) + 0.0:.6f}")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    return path


def body_geometry():
    """(length [m], centre of pressure offset from the centre of mass along body x [m])."""
    panels = sphere_cone_panels()
    length = panels[3]
    x_cp = newtonian_coefficients(math.radians(4.0), panels=panels)[2]
    return length, x_cp + COM_FRACTION * length


def wind_angles(traj, earth_omega):
    """(alpha, beta) [rad], shape (T,), of object 0: the velocity relative to the co-rotating air
    (v - omega_E x r, ECI) in body axes, alpha = atan2(w, u), beta = asin(v / |v|)."""
    r, v, q = traj.position[:, 0], traj.velocity[:, 0], traj.q[:, 0]
    body = rotate_inv(q, v - np.cross([0.0, 0.0, earth_omega], r))
    speed = np.linalg.norm(body, axis=1)
    return np.arctan2(body[:, 2], body[:, 0]), np.arcsin(np.clip(body[:, 1] / speed, -1.0, 1.0))


def run(duration=45.0, *, alpha0_deg=20.0, device=None, record_every=0.02, table=TABLE):
    """Fly the body for ``duration`` [s] from 120 km; returns (sim, trajectory, alpha, beta)."""
    length, cop_x = body_geometry()
    aero = Aero(AeroTable.from_csv(table), ref_area=math.pi * BASE_RADIUS ** 2, ref_length=length,
                cop_body=(cop_x, 0.0, 0.0))
    earth = avid_warp.Earth()
    sim = avid_warp.Simulation("ECI", avid_warp.GravityModel.zonal(2), earth=earth, device=device,
                               atmosphere=ExponentialAtmosphere(), rotation="coupled")
    body = avid_warp.Body("rv", MASS, shape=avid_warp.Cone(BASE_RADIUS, length), inertia=INERTIA)
    radius = WGS84_A + 120e3
    r = np.array([radius, 0.0, 0.0])
    gamma = math.radians(-15.0)
    v_air = 7000.0 * np.array([math.sin(gamma), math.cos(gamma), 0.0])  # relative to the air, due east
    v = v_air + np.cross([0.0, 0.0, earth.omega], r)
    # body x along the relative wind turned by alpha0 in the pitch plane (about the orbit normal)
    x_body = v_air / np.linalg.norm(v_air)
    north = np.array([0.0, 0.0, 1.0])  # the path's normal; body y (right) points south, body z down
    a = math.radians(alpha0_deg)
    nose = math.cos(a) * x_body + math.sin(a) * np.cross(x_body, north)  # nose above the wind: alpha > 0
    y_body = -north
    q = matrix_to_quat(np.stack([nose, y_body, np.cross(nose, y_body)], axis=1))
    sim.add(body, r=r, v=v, q=q, aero=aero, suborbital=True)
    traj = sim.run(duration, rtol=1e-9, atol=1e-6, record_every=record_every)
    alpha, beta = wind_angles(traj, earth.omega)
    return sim, traj, alpha, beta


def amplitudes(t, alpha, window=2.0):
    """(window centres [s], max |alpha| [rad]) over consecutive windows of ``window`` seconds."""
    edges = np.arange(t[0], t[-1] + 1e-9, window)
    centres, amps = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (t >= lo) & (t < hi)
        if np.any(inside):
            centres.append(0.5 * (lo + hi))
            amps.append(float(np.max(np.abs(alpha[inside]))))
    return np.array(centres), np.array(amps)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=45.0, help="simulated time [s]")
    parser.add_argument("--alpha0", type=float, default=20.0, help="initial angle of attack [deg]")
    parser.add_argument("--device", default=None, help="Warp device (cpu, cuda:0)")
    parser.add_argument("--write-table", metavar="PATH", help="write the Newtonian table to PATH and exit")
    args = parser.parse_args(argv)
    if args.write_table:
        print(f"wrote {write_table(args.write_table)}")
        return args.write_table
    start = time.perf_counter()
    sim, traj, alpha, beta = data = run(args.duration, alpha0_deg=args.alpha0, device=args.device)
    wall = time.perf_counter() - start
    altitude = np.linalg.norm(traj.position[:, 0], axis=1) - WGS84_A
    speed = np.linalg.norm(traj.velocity[:, 0], axis=1)
    print(f"device {sim.device}: {traj.t[-1]:.1f} s of re-entry in {wall:.1f} s wall, {int(traj.steps.sum())} steps")
    print("   t [s]  altitude [km]  speed [m/s]  max |alpha| in the window [deg]")
    centres, amps = amplitudes(traj.t, alpha, window=max(args.duration / 15.0, 0.5))
    for c, amp in zip(centres, amps):
        k = int(np.argmin(np.abs(traj.t - c)))
        print(f"{c:8.1f}  {altitude[k] / 1e3:13.1f}  {speed[k]:11.0f}  {math.degrees(amp):8.2f}")
    print(f"largest |beta| {math.degrees(np.max(np.abs(beta))):.3f} deg (the Earth's rotation tilts the wind)")
    return data


if __name__ == "__main__":
    main()
