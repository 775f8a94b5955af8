"""A study's products, each built by one function from the typed results.

One packing's (:mod:`.per_replica`, :mod:`.summary`, :mod:`.report`), the
study's top ones (:mod:`.over_replicas`), the tables that points.csv,
study.h5's points and both reports read (:mod:`.tables`, their cells'
formatting in :mod:`.cells`), and the figures (:mod:`.figure_index`, drawn in
:mod:`.figures`, :mod:`.run_figures`, :mod:`.replica_figures`).
"""
