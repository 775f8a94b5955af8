"""Analyses of records: pure functions and compute objects, no LAMMPS.

* :mod:`~vane_dem.analysis.threshold` -- the static threshold sigma_Y of a ramp record;
* :mod:`~vane_dem.analysis.creep` -- logarithmic and linear creep, gamma_dot_inf with its interval;
* :mod:`~vane_dem.analysis.fit` -- the fluidity model fitted to recorded stress and strain (its pieces:
  ``fit_data``, ``fit_propagators``, ``fit_problem``, ``fit_starts``, ``fit_uncertainty``, ``fit_result``);
* :mod:`~vane_dem.analysis.trajectory` -- LAMMPS dumps through MDAnalysis;
* :mod:`~vane_dem.analysis.d2min` -- Falk and Langer's non-affine displacement of each grain;
* :mod:`~vane_dem.analysis.rearrangements` -- rearrangement events and their rate (an AnalysisBase);
* :mod:`~vane_dem.analysis.event_maps` -- the events' space-time maps, drawn;
* :mod:`~vane_dem.analysis.fluidity_correlation` -- the event rate against the fitted fluidity.
"""
