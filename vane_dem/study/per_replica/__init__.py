"""The analysis of one packing.

Stages on the records (:mod:`.analyse`, :mod:`.settling`, :mod:`.events`)
that each return a typed result (:mod:`.results`).
"""
