"""Reasoning riding along a run: the diagnoser and the prognoser on the streams.

The algorithms themselves are the ``reasoning`` package.
"""
