"""Plants the closed loop flies: the linear truth model and the nonlinear JSBSim aircraft."""

from flightid.testbed.plants.base import Plant
from flightid.testbed.plants.jsbsim_plant import JSBSimPlant
from flightid.testbed.plants.linear import LinearPlant

__all__ = ["JSBSimPlant", "LinearPlant", "Plant"]
