"""Teleoperation, estimation, sensor ingest and simulation nodes of the CTR stack."""
