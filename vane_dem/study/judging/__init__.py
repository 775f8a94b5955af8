"""Judging.

:mod:`.judge`: the one judge, the state of a run against its hold and whether
a point is decided; :mod:`.verdict`: the verdict on the letter's claims.
"""
