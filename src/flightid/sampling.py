"""Zero-order-hold sampling of a continuous linear model, shared by the truth model, the linear
plant and the reference model."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from flightid.errors import InputError

__all__ = ["discretize"]


def discretize(A_continuous: np.ndarray, B_continuous: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: ``A = exp(Ac dt)``, ``B = int_0^dt exp(Ac s) ds Bc``.

    Both come from one matrix exponential of the block matrix ``[[Ac, Bc], [0, 0]] dt``, which
    needs no inverse of ``Ac`` (singular here: the bank angle is a pure integral of the rates).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"sample time dt = {dt} s; expected a number > 0")
    n, m = np.shape(B_continuous)
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A_continuous
    block[:n, n:] = B_continuous
    transition = scipy.linalg.expm(block * dt)
    return transition[:n, :n], transition[:n, n:]
