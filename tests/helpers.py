"""Shared test utilities: orbital elements, Kepler initial states (independent of the package)."""

import numpy as np

MU = 3.986004415e14  # EGM2008 GM [m^3/s^2], the package's default point-mass GM
R_EARTH = 6378136.3


def elements_to_state(a, e, inc, raan, argp, nu, mu=MU):
    """Classical elements [m, -, rad] -> (r, v) in the inertial frame."""
    p = a * (1 - e * e)
    r_pf = p / (1 + e * np.cos(nu)) * np.array([np.cos(nu), np.sin(nu), 0.0])
    v_pf = np.sqrt(mu / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])
    c, s = np.cos, np.sin
    rot = (
        np.array([[c(raan), -s(raan), 0], [s(raan), c(raan), 0], [0, 0, 1]])
        @ np.array([[1, 0, 0], [0, c(inc), -s(inc)], [0, s(inc), c(inc)]])
        @ np.array([[c(argp), -s(argp), 0], [s(argp), c(argp), 0], [0, 0, 1]])
    )
    return rot @ r_pf, rot @ v_pf


def state_to_raan_argp(r, v, mu=MU):
    """RAAN and argument of perigee [rad] of states r, v (..., 3), unwrapped along the first axis."""
    h = np.cross(r, v)
    node = np.cross([0.0, 0.0, 1.0], h)
    raan = np.arctan2(node[..., 1], node[..., 0])
    e_vec = np.cross(v, h) / mu - r / np.linalg.norm(r, axis=-1, keepdims=True)
    n_hat = node / np.linalg.norm(node, axis=-1, keepdims=True)
    h_hat = h / np.linalg.norm(h, axis=-1, keepdims=True)
    argp = np.arctan2(np.einsum("...i,...i", np.cross(n_hat, e_vec), h_hat), np.einsum("...i,...i", n_hat, e_vec))
    return np.unwrap(raan, axis=0), np.unwrap(argp, axis=0)


def signal_after_rows(code, rows, sig, *, root):
    """Run ``code`` (a recording script that prints ``row ...`` per output row) in a Python subprocess
    with ``root`` on PYTHONPATH, send it ``sig`` once it has printed ``rows`` such lines, and return the
    finished process (a 180 s watchdog kills a hung child, so it cannot hang the suite)."""
    import os
    import subprocess
    import sys
    import threading

    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, cwd=root, text=True)
    watchdog = threading.Timer(180.0, proc.kill)
    watchdog.start()
    try:
        seen = 0
        while seen < rows:
            line = proc.stdout.readline()
            if not line:
                raise AssertionError(f"subprocess ended early: {proc.stderr.read()[-2000:]}")
            seen += line.startswith("row ")
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc
