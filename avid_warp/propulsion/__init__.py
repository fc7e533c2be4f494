"""Propulsion: thrust profiles, finite and impulsive burns, propellant mass (issue 16).

    from avid_warp.propulsion import FiniteBurn, ImpulsiveBurn, ThrustProfile

    sim.add(body, r=r, v=v, propellant=200.0)                      # dry mass = mass - 200 kg
    motor = ThrustProfile.from_csv("assets/thrust/boost.csv")       # time [s], thrust [N]
    sim.add_burn([0], FiniteBurn(motor, start=10.0, direction=(1, 0, 0), frame="body", isp=250.0))
    sim.add_burn([0], ImpulsiveBurn((0.0, 5.0, 0.0), time=3600.0, frame="VNB", isp=300.0))
    sim.run(7200.0)
    sim.burn_log()                                                  # propellant used, delta-v delivered

Device side: kernels/propulsion.py (the phase, mass and breakpoint rules are in its docstring).
"""

from .burns import FRAMES, FiniteBurn, ImpulsiveBurn
from .plan import LOG_FIELDS, BurnPlan
from .profile import G0, ISP_RANGE, ThrustProfile

__all__ = ["FRAMES", "FiniteBurn", "ImpulsiveBurn", "LOG_FIELDS", "BurnPlan", "G0", "ISP_RANGE", "ThrustProfile"]
