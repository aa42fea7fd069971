"""flightid.aircraft."""
