"""Named estimator variants the studies and campaigns compare: a method and its options (light to import)."""

#: label -> (method, options). ``mv_paper``: the bias correction of eq. (21) as the paper has it,
#: without its closed-loop extension; ``mv_prior``: the paper's prior second moment T (29, 30)
#: instead of the conditional one; ``mv_nobr``: no bias correction at all; ``ekf_oe``: the EKF with
#: almost no state process noise (1 % of the measurement noise), close to an output-error estimator.
VARIANTS = {
    "mv": ("mv", {}),
    "mv_paper": ("mv", {"closed_loop_correction": False}),
    "mv_prior": ("mv", {"second_moment": "prior"}),
    "mv_nobr": ("mv", {"bias_reduction": False}),
    "wls": ("wls", {}),
    "ekf": ("ekf", {}),
    "ekf_oe": ("ekf", {"state_process_fraction": 0.01}),
    "sa": ("sa", {}),
    "bcls": ("bcls", {}),
    "iv": ("iv", {}),
    "decoupled": ("decoupled", {}),
}

#: The closed-loop study's estimators: the default (the EKF), MV, MV with the paper's correction only,
#: and the other peers.
CLOSED_LOOP_ESTIMATORS = ("ekf", "mv", "mv_paper", "wls", "ekf_oe", "decoupled", "bcls", "sa", "iv")

#: The open-loop study's variants. Its known rows are the truth model's, exactly, so MV keeps their
#: equation errors' correlation with the identified rows' (known_rows="correlated", docs/method.md section 2),
#: the information they carry; mv_paper is mv there (no feedback, no closed-loop term), and mv_prior
#: is left out: with the rows correlated its exact R_omega holds T - qh qh^T, which is no covariance
#: once qh moves past q(0), and R_omega loses definiteness (docs/closed_loop_bias.md section 6).
OPEN_LOOP_VARIANTS = {label: (method, {**options, "known_rows": "correlated"} if method == "mv" else options)
                      for label, (method, options) in VARIANTS.items() if label not in ("mv_paper", "mv_prior")}

#: The fault table's estimators by default: the default identifier (the EKF), MV, MV with a random
#: walk (``mv_rw``, built per aircraft in fault_report.py), WLS.
FAULT_TABLE_METHODS = ("ekf", "mv", "mv_rw", "wls")
