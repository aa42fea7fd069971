"""Which estimators each study flies by default, and the open-loop study's rules (light to import).

Every method name, a variant's too, is resolved by :mod:`flightid.identification.registry`; this
module only names the studies' defaults.
"""

from __future__ import annotations

from typing import Any

#: The closed-loop study's estimators: the default (the EKF, its process noise adapted), the EKF with
#: it fixed, MV, MV with the paper's correction only, and the other peers.
CLOSED_LOOP_ESTIMATORS = ("ekf", "ekf_fixed", "mv", "mv_paper", "wls", "ekf_oe", "decoupled", "bcls", "sa", "iv")

#: The open-loop study's estimators by default: every built-in and variant but those it refuses
#: (:data:`OPEN_LOOP_REFUSED`) and mv_rw (a random walk for a changing aircraft; the study's is fixed).
OPEN_LOOP_ESTIMATORS = ("mv", "mv_nobr", "wls", "ekf", "ekf_fixed", "ekf_oe", "sa", "bcls", "iv", "decoupled")
#: Variants the open-loop study refuses: mv_paper is mv there (no feedback, no closed-loop term), and
#: mv_prior's exact R_omega holds T - qh qh^T once the known rows are correlated (below), which is no
#: covariance once qh moves past q(0), and R_omega loses definiteness (docs/closed_loop_bias.md section 6).
OPEN_LOOP_REFUSED = ("mv_paper", "mv_prior")


def open_loop_options(base: str | None) -> dict[str, Any]:
    """The options the open-loop study adds to a method of built-in ``base`` (None: a researcher's
    class, nothing added). Its known rows are the truth model's, exactly, so MV keeps their equation
    errors' correlation with the identified rows' (known_rows="correlated", docs/method.md section 2),
    the information they carry."""
    return {"known_rows": "correlated"} if base == "mv" else {}


#: The fault table's estimators by default: the default identifier (the EKF), MV, MV with a random
#: walk (``mv_rw``), WLS.
FAULT_TABLE_METHODS = ("ekf", "mv", "mv_rw", "wls")
