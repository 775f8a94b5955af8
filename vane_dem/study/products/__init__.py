"""A study's products, each built by one function from the typed results.

One packing's (:mod:`.per_replica`, :mod:`.summary`, :mod:`.report`), the
study's top ones (:mod:`.over_replicas`), and the figures
(:mod:`.figure_index`, drawn in :mod:`.figures`, :mod:`.run_figures`,
:mod:`.replica_figures`).
"""
