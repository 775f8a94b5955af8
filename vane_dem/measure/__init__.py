"""Measurements on records: pure functions and compute objects, no LAMMPS.

The package's own record-analysis layer (studies and benchmarks live in the
repository's top-level ``analysis/`` folder, outside the package).

* :mod:`~vane_dem.measure.threshold` -- the static threshold sigma_Y of a ramp record;
* :mod:`~vane_dem.measure.creep` -- logarithmic and linear creep, gamma_dot_inf with its interval;
* :mod:`~vane_dem.measure.flow_threshold` -- the flow threshold sigma_D without a fit: bisection on holds that arrest or flow;
* :mod:`~vane_dem.measure.fit` -- the fluidity model fitted to recorded stress and strain (its pieces:
  ``fit_data``, ``fit_propagators``, ``fit_problem``, ``fit_starts``, ``fit_uncertainty``, ``fit_result``);
* :mod:`~vane_dem.measure.trajectory` -- LAMMPS dumps through MDAnalysis;
* :mod:`~vane_dem.measure.d2min` -- Falk and Langer's non-affine displacement of each grain;
* :mod:`~vane_dem.measure.rearrangements` -- rearrangement events and their rate (an AnalysisBase);
* :mod:`~vane_dem.measure.event_maps` -- the events' space-time maps, drawn;
* :mod:`~vane_dem.measure.fluidity_correlation` -- the event rate against the fitted fluidity.
"""
