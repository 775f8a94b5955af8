"""Running a study's runs.

:mod:`.runner`: the runner hook (LAMMPS by default); :mod:`.execute`: the
local pool or Dask; :mod:`.arrest`: the waves of each replica's dynamical
threshold.  A run's length follows its state: stop rules asked where their
trigger (:mod:`vane_dem.dem.triggers`) fires while it runs
(:mod:`.early_stop`, :mod:`.rest`), and the lengthening between waves
(:mod:`.lengths`).
"""
