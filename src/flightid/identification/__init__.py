"""flightid.identification."""
