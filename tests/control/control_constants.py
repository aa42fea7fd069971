"""Constants of the F-16-like lateral fixture (a uniquely named module: tests import it by name)."""

DT = 0.2
TAN_THETA = 0.03  # trim pitch attitude in the bank kinematics phi' = p + tan(theta) r
G_OVER_V = 9.81 / 300.0
#: The F-16's surface travel (aileron 21.5 deg, rudder 30 deg), as its JSBSim file gives it.
LIMITS_RAD = (0.3752457891787809, 0.5235987755982988)
