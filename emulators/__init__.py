"""Emulators: the stand's hardware in software, speaking the real wire protocols."""
