"""Named estimator variants the studies compare: a method and its options (light to import)."""

#: label -> (method, options).
VARIANTS = {
    "mv": ("mv", {}),
    "mv_nobr": ("mv", {"bias_reduction": False}),
    "wls": ("wls", {}),
    "ekf": ("ekf", {}),
    "sa": ("sa", {}),
    "bcls": ("bcls", {}),
    "iv": ("iv", {}),
}
