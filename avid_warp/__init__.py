"""avid_warp: massively parallel 6DOF dynamics of space vehicles and debris with NVIDIA Warp.

The public API is re-exported here and loaded lazily, so ``import avid_warp`` stays cheap (Warp
initialises only when a simulation or a kernel is first needed).
"""

__version__ = "0.1.0"

from ._paths import ensure_kernels_importable as _ensure_kernels_importable

_ensure_kernels_importable()

_EXPORTS = {
    "Body": "bodies",
    "Sphere": "shapes",
    "Ellipsoid": "shapes",
    "Cylinder": "shapes",
    "Cone": "shapes",
    "Box": "shapes",
    "Mesh": "shapes",
    "Earth": "frames",
    "GravityModel": "gravity",
    "Simulation": "sim",
    "SimulationError": "sim",
    "Population": "population",
    "ForceTerm": "forces",
    "lambert": "lambert",
    "Recorder": "recorder",
    "read_run": "recorder",
    "export_usd": "usd",
    "EventLayer": "events",
    "CollisionConfig": "collisions",
    "OverlapError": "collisions",
    "OverlapWarning": "collisions",
}
_SUBMODULES = ("gravity", "coords", "kepler", "torque_free", "frames", "constants", "forces", "integrators", "generators")

__all__ = sorted(_EXPORTS) + list(_SUBMODULES) + ["__version__"]


def __getattr__(name):
    import importlib

    if name in _EXPORTS:
        module = importlib.import_module(f".{_EXPORTS[name]}", __name__)
        value = getattr(module, name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        module = importlib.import_module(f".{name}", __name__)
        globals()[name] = module
        return module
    raise AttributeError(f"module 'avid_warp' has no attribute {name!r}")
