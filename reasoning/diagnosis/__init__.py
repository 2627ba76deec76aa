"""Hybrid diagnosis of the test actuator from its driver streams."""
