"""Scenario and stand files: reading them (TOML) and validating every value before anything is
sent to a stand.
"""
