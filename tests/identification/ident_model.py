"""The identification tests' fighter lateral model and its simulation (a uniquely named module:
tests import it by name, which a second ``conftest`` elsewhere in the tree would shadow).

The model is illustrative (not the paper's, whose matrices are not in the text): continuous
lateral-directional dynamics in x = (p, r, beta, phi) [rad/s, rad/s, rad, rad], u = (aileron,
rudder) [rad], with a roll mode near -2.9 1/s, a lightly damped Dutch roll (about 4.4 rad/s,
damping about 0.09) and a slow spiral, discretised by zero-order hold at T = 0.2 s.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import cont2discrete

T = 0.2
# Continuous model. Rows: L (roll), N (yaw), Y/V (sideslip), kinematics (bank).
A_CONT = np.array([
    [-3.0, 0.4, -25.0, 0.0],      # p_dot = Lp p + Lr r + Lbeta beta
    [-0.05, -0.4, 18.0, 0.0],     # r_dot = Np p + Nr r + Nbeta beta
    [0.05, -1.0, -0.3, 0.033],    # beta_dot = alpha p - r + Ybeta beta + (g/V) phi
    [1.0, 0.05, 0.0, 0.0],        # phi_dot = p + tan(theta) r
])
B_CONT = np.array([
    [20.0, 3.0],
    [-1.0, -6.0],
    [0.0, 0.05],
    [0.0, 0.0],
])
#: Noise levels of docs/method.md section 10: 2, 1, 0.5, 1 deg (/s) on p, r, beta, phi.
SIGMA = np.deg2rad([2.0, 1.0, 0.5, 1.0])


def discrete_model() -> np.ndarray:
    """[A B] (4, 6) by zero-order hold at T (scipy.signal.cont2discrete)."""
    Ad, Bd, *_ = cont2discrete((A_CONT, B_CONT, np.eye(4), np.zeros((4, 2))), T, method="zoh")
    return np.hstack([Ad, Bd])


def inputs(N: int) -> np.ndarray:
    """(N, 2): aileron square wave 5 deg at 0.4 Hz (cosine phase, docs/method.md section 10) and a rudder
    square wave 2 deg at 0.17 Hz so that every parameter is excited."""
    t = T * np.arange(N)
    aileron = np.deg2rad(5.0) * np.where(np.cos(2 * np.pi * 0.4 * t) >= 0, 1.0, -1.0)
    rudder = np.deg2rad(2.0) * np.where(np.sin(2 * np.pi * 0.17 * t) >= 0, 1.0, -1.0)
    return np.column_stack([aileron, rudder])


def simulate(theta: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free states x (N+1, 4) from x(0) = 0 and the inputs u (N, 2)."""
    A, B = theta[:, :4], theta[:, 4:]
    u = inputs(N)
    Bu = u @ B.T
    x = np.zeros((N + 1, 4))
    for k in range(N):
        x[k + 1] = A @ x[k] + Bu[k]
    return x, u


def noisy(x: np.ndarray, sigma: np.ndarray, runs: int, seed: int) -> np.ndarray:
    """(runs, N+1, n) measurements y = x + eta, eta ~ N(0, diag(sigma^2)), seeded."""
    rng = np.random.default_rng(seed)
    return x[None] + sigma * rng.standard_normal((runs,) + x.shape)
