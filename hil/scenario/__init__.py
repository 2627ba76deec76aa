"""Scenario and stand files: reading them (TOML) and validating every value.

Every value is checked before anything is sent to a stand.
"""
