"""Gravity models: host-side configuration of the device's ``GravityField`` (kernels/gravity.py).

Four kinds: a point mass, zonal J2..J_n, full spherical harmonics to degree and order 70 (EGM2008 or
EGM96, each with its own GM and reference radius) and a uniform field for short, low, flat-Earth
flights. ``acceleration(r_ecf)`` evaluates a model on a batch of positions through a Warp launch::

    import avid_warp
    g = avid_warp.dynamics.gravity.acceleration([7.0e6, 0.0, 0.0], degree=20)          # [m/s^2], ECF
    model = avid_warp.GravityModel.harmonics(70, model="EGM96", gradient_torque=True)
"""

import math
from dataclasses import dataclass, field as dc_field
from functools import lru_cache

import numpy as np

from .._paths import asset_path
from ..constants import EGM2008_A, EGM2008_GM, EGM96_A, EGM96_GM, STANDARD_GRAVITY
from ..device import init_warp, pick_device
from ..kernels import ids
from ..validation import as_float_array, positive

MAX_DEGREE = 70
"""Highest degree/order shipped in assets/egm*_n70.csv."""

_MODELS = {
    "EGM2008": ("egm2008_n70.csv", EGM2008_GM, EGM2008_A),
    "EGM96": ("egm96_n70.csv", EGM96_GM, EGM96_A),
}
_KINDS = ids.GRAVITY_KINDS  # the kind id on the device is the index of its name


def _model_name(model):
    if not isinstance(model, str) or model.upper() not in _MODELS:
        raise ValueError(f"model must be one of {sorted(_MODELS)}, got {model!r}")
    return model.upper()


def _int_in_range(value, name, lo, hi):
    """``value`` as an int in [lo, hi]; bools, NaN and non-integral floats are rejected."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not ok and isinstance(value, (float, np.floating)) and math.isfinite(value) and value == int(value):
        ok = True
    if not ok or not lo <= int(value) <= hi:
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


@lru_cache(maxsize=None)
def _coefficient_table(model):
    """(C, S) fully normalised, shape (71, 71), lower triangle [n, m]; read once per model."""
    data = np.loadtxt(asset_path(_MODELS[model][0]), delimiter=",", skiprows=1)
    n, m = data[:, 0].astype(int), data[:, 1].astype(int)
    c = np.zeros((MAX_DEGREE + 1, MAX_DEGREE + 1))
    s = np.zeros_like(c)
    c[n, m], s[n, m] = data[:, 2], data[:, 3]
    c.flags.writeable = s.flags.writeable = False
    return c, s


def load_coefficients(model="EGM2008", degree=MAX_DEGREE):
    """Fully normalised (C_nm, S_nm) of ``model`` to ``degree``: two float64 arrays of shape
    (degree+1, degree+1), entry [n, m] for m <= n, zero above the diagonal (geodesy 4-pi
    normalisation, no Condon-Shortley phase, tide-free; degree 1 is zero)."""
    name = _model_name(model)
    degree = _int_in_range(degree, "degree", 0, MAX_DEGREE)
    c, s = _coefficient_table(name)
    return c[: degree + 1, : degree + 1].copy(), s[: degree + 1, : degree + 1].copy()


def _harmonics_table(c, s, degree, order):
    """Pines recursion factors and scaled coefficients, 8 per (column k, degree j) in loop order.

    Layout and formulas: kernels/gravity.py docstring (Pines 1973; Lundberg & Schutz 1988).
    """
    n_top = degree + 1
    rows = []
    diag = 1.0  # Abar_kk = N_kk (2k-1)!!: Abar_11 = sqrt(3), Abar_kk = Abar_(k-1)(k-1) sqrt((2k+1)/(2k))
    for k in range(1, order + 2):
        diag = math.sqrt(3.0) if k == 1 else diag * math.sqrt((2 * k + 1) / (2 * k))
        m = k - 1
        half = 0.5 if m == 0 else 1.0  # (2 - delta_m0) / 2
        for j in range(k, n_top + 1):
            if j == k:
                alpha, beta = diag, 0.0
            else:
                alpha = math.sqrt((2 * j + 1) * (2 * j - 1) / ((j - k) * (j + k)))
                beta = 0.0 if j == k + 1 else math.sqrt(
                    (2 * j + 1) * (j + k - 1) * (j - k - 1) / ((2 * j - 3) * (j + k) * (j - k)))
            row = [alpha, beta, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            if k <= order and j <= degree:
                row[2], row[3] = k * c[j, k], k * s[j, k]
            if j <= degree:
                f3 = math.sqrt(half * (j - m) * (j + m + 1))
                row[4], row[5] = f3 * c[j, m], f3 * s[j, m]
            n = j - 1
            f4 = math.sqrt(half * (2 * n + 1) / (2 * n + 3) * (n + m + 1) * (n + m + 2))
            row[6], row[7] = f4 * c[n, m], f4 * s[n, m]
            rows.append(row)
    table = np.asarray(rows, dtype=np.float64).reshape(len(rows), ids.HARM_STRIDE)  # the kernel's row width
    return table.ravel()


def _zonal_table(j_n, degree):
    """Per j = 2..degree+1: (2j-1)/(j-1), j/(j-1), J_j, J_(j-1) with J_1 = J_(degree+1) = 0."""
    j_ext = np.zeros(degree + 2)
    j_ext[2 : degree + 1] = j_n[2 : degree + 1]
    rows = [[(2 * j - 1) / (j - 1), j / (j - 1), j_ext[j], j_ext[j - 1]] for j in range(2, degree + 2)]
    table = np.asarray(rows, dtype=np.float64).reshape(len(rows), ids.ZONAL_STRIDE)  # the kernel's row width
    return table.ravel()


@dataclass(frozen=True)
class GravityModel:
    """An immutable gravity model; build it with one of the class constructors.

    kind:    "point", "zonal", "harmonics" or "uniform".
    mu:      GM [m^3/s^2] (0 for the uniform field).
    radius:  reference radius of the coefficients [m] (0 for the uniform field).
    degree:  highest degree N (0 for point and uniform).
    order:   highest order M (0 for point, zonal, uniform and symmetric harmonics).
    model:   "EGM2008", "EGM96", or None (point, uniform).
    gradient_torque: whether simulations add the gravity-gradient torque.
    uniform_acc_ecf: acceleration of the uniform field in ECF [m/s^2] (zeros otherwise).
    """

    kind: str
    mu: float
    radius: float
    degree: int = 0
    order: int = 0
    model: str = None
    gradient_torque: bool = False
    uniform_acc_ecf: tuple = (0.0, 0.0, 0.0)
    _table: bytes = dc_field(default=b"", repr=False, compare=False)
    _fields: dict = dc_field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"kind must be one of {_KINDS}, got {self.kind!r}")
        if not isinstance(self.gradient_torque, (bool, np.bool_)):
            raise ValueError(f"gradient_torque must be True or False, got {self.gradient_torque!r}")

    @classmethod
    def point_mass(cls, mu=EGM2008_GM, *, gradient_torque=False):
        """Point mass -mu r / |r|^3; ``mu`` [m^3/s^2] > 0 (default EGM2008's GM)."""
        mu = positive(mu, "mu")
        return cls("point", mu, EGM2008_A, gradient_torque=gradient_torque)

    @classmethod
    def zonal(cls, degree, *, model="EGM2008", gradient_torque=False):
        """Zonal harmonics J2..J_degree (2 <= degree <= 70) of ``model``, with its GM and radius."""
        name = _model_name(model)
        degree = _int_in_range(degree, "degree", 2, MAX_DEGREE)
        c, _ = _coefficient_table(name)
        n = np.arange(MAX_DEGREE + 1)
        j_n = -c[:, 0] * np.sqrt(2.0 * n + 1.0)  # unnormalised J_n = -C_n0 sqrt(2n+1)
        table = _zonal_table(j_n, degree)
        _, mu, radius = _MODELS[name]
        return cls("zonal", mu, radius, degree, 0, name, gradient_torque, _table=table.tobytes())

    @classmethod
    def harmonics(cls, degree, order=None, *, model="EGM2008", symmetric=False, gradient_torque=False):
        """Spherical harmonics of ``model`` to ``degree`` (0..70) and ``order`` (0..degree, default
        ``degree``); ``symmetric=True`` keeps only the m = 0 terms (order 0)."""
        name = _model_name(model)
        degree = _int_in_range(degree, "degree", 0, MAX_DEGREE)
        if not isinstance(symmetric, (bool, np.bool_)):
            raise ValueError(f"symmetric must be True or False, got {symmetric!r}")
        order = degree if order is None else _int_in_range(order, "order", 0, degree)
        if symmetric:
            order = 0
        c, s = _coefficient_table(name)
        table = _harmonics_table(c, s, degree, order)
        _, mu, radius = _MODELS[name]
        return cls("harmonics", mu, radius, degree, order, name, gradient_torque, _table=table.tobytes())

    @classmethod
    def uniform(cls, g=STANDARD_GRAVITY, *, down_ecf=(0.0, 0.0, -1.0), gradient_torque=False):
        """Uniform field of magnitude ``g`` [m/s^2] >= 0 along the direction ``down_ecf`` (ECF,
        normalised here); independent of position. Its gradient torque is zero."""
        g = positive(g, "g", allow_zero=True)
        down = as_float_array(down_ecf, "down_ecf", shape=(3,))
        norm = float(np.linalg.norm(down))
        if norm == 0.0:
            raise ValueError(f"down_ecf must be a non-zero direction, got {tuple(down.tolist())!r}")
        acc = tuple(float(x) for x in g * down / norm)
        return cls("uniform", 0.0, 0.0, gradient_torque=gradient_torque, uniform_acc_ecf=acc)

    def field(self, device=None):
        """The device ``GravityField`` struct of this model on ``device`` (cached per device)."""
        wp = init_warp()
        dev = pick_device(device)
        key = str(dev)
        cached = self._fields.get(key)
        if cached is not None:
            return cached
        from ..kernels import gravity as kg  # lazy: Warp kernels (0.3-0.5 s)

        f = kg.GravityField()
        f.kind = ids.GRAVITY_KINDS.index(self.kind)
        f.mu = self.mu
        f.radius = self.radius
        f.degree = self.degree
        f.order = self.order
        f.uniform_acc_ecf = wp.vec3d(*self.uniform_acc_ecf)
        table = np.frombuffer(self._table, dtype=np.float64) if self._table else np.zeros(1)
        f.table = wp.array(table, dtype=wp.float64, device=dev)
        self._fields[key] = f
        return f


@lru_cache(maxsize=64)
def _harmonics_model(degree, order, model, symmetric):
    return GravityModel.harmonics(degree, order, model=model, symmetric=symmetric)


def _launch(kernel, model, device, arrays):
    """Launch ``kernel(*inputs, field, out)`` over (N, 3) numpy ``arrays``; return (N, 3) numpy."""
    from ..kernels import gravity as kg  # noqa: F401  # lazy: Warp kernels (0.3-0.5 s)

    wp = init_warp()
    dev = pick_device(device)
    inputs = [wp.array(a, dtype=wp.vec3d, device=dev) for a in arrays]
    out = wp.full(len(arrays[0]), wp.vec3d(np.nan, np.nan, np.nan), dtype=wp.vec3d, device=dev)
    wp.launch(kernel, dim=len(arrays[0]), inputs=[*inputs, model.field(dev), out], device=dev)
    return out.numpy()


def acceleration(r_ecf, *, degree=MAX_DEGREE, order=None, model="EGM2008", symmetric=False, device="cpu"):
    """Gravitational acceleration [m/s^2] in ECF of the spherical-harmonic ``model`` at ``r_ecf``.

    r_ecf: position(s) from the Earth's centre in ECF [m], shape (3,) or (N, 3), non-zero.
    degree, order, model, symmetric: as ``GravityModel.harmonics``. Returns the shape of ``r_ecf``.
    A ``GravityModel`` may be passed as ``model`` to evaluate any kind (degree/order then ignored).
    """
    gm = model if isinstance(model, GravityModel) else _harmonics_model(degree, order, model, symmetric)
    r = _positions(r_ecf, "r_ecf")
    acc = _launch(_kernels().gravity_acc_kernel, gm, device, [r.reshape(-1, 3)])
    return acc.reshape(r.shape)


def gravity_gradient_torque(r_body, inertia, *, model=None, device="cpu"):
    """Gravity-gradient torque [N m] in body axes: 3 mu / r^5 (r_b x I r_b).

    r_body:  Earth centre -> centre of mass in BODY axes [m], shape (3,) or (N, 3).
    inertia: principal inertias [kg m^2], shape (3,) or (N, 3) (broadcast against r_body).
    model:   a ``GravityModel`` (default: point mass with EGM2008's GM; only mu matters).
    """
    gm = GravityModel.point_mass() if model is None else model
    if not isinstance(gm, GravityModel):
        raise TypeError(f"model must be a GravityModel, got {type(model).__name__}")
    r = _positions(r_body, "r_body")
    i = as_float_array(inertia, "inertia")
    if i.shape[-1:] != (3,) or i.ndim > 2 or np.any(i < 0.0):
        raise ValueError(f"inertia must be principal inertias >= 0 of shape (3,) or (N, 3), got {i.tolist()!r}")
    try:
        shape = np.broadcast_shapes(r.shape, i.shape)
    except ValueError as exc:
        raise ValueError(f"inertia of shape {i.shape} does not match r_body of shape {r.shape}") from exc
    r2, i2 = (np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, 3)) for a in (r, i))
    torque = _launch(_kernels().gravity_torque_kernel, gm, device, [i2, r2])
    return torque.reshape(shape)


def _positions(value, name):
    r = as_float_array(value, name)
    if r.shape[-1:] != (3,) or r.ndim > 2:
        raise ValueError(f"{name} must have shape (3,) or (N, 3), got {r.shape}")
    if np.any(np.einsum("...i,...i->...", r, r) == 0.0):
        raise ValueError(f"{name} must be non-zero (gravity is singular at the Earth's centre)")
    return r


def _kernels():
    from ..kernels import gravity as kg  # lazy: Warp kernels (0.3-0.5 s)

    return kg
