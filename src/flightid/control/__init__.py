"""flightid.control."""
