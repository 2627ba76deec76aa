"""Flights: the aircraft adapter (ERITS loads) and flight replay, logged or live."""
