"""flightid: on-line minimum-variance identification and adaptive flight control on JSBSim.

Subpackages
-----------
aircraft
    JSBSim F-16 loading, flight conditions, trim, linearisation and the FC2 truth model.
identification
    Recursive parameter estimators (Kotob & Kaufman's minimum variance filter and its peers).
control
    Reference model, discrete LQR and the Alag-Kaufman model-following law.
testbed
    Plants, scenarios, the closed loop, campaigns, telemetry and the command line.
"""

__version__ = "0.1.0"
