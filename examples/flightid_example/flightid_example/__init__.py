"""A researcher's identifier (:class:`~flightid_example.rls.ForgettingRLS`) and control law
(:class:`~flightid_example.laws.FixedGainLaw`) for flightid; docs/extending.md walks through them."""
