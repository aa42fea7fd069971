"""flightid.testbed."""
