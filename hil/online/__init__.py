"""Reasoning riding along a run: the diagnoser and the prognoser wired to the stand's streams
(the algorithms themselves are the ``reasoning`` package).
"""
