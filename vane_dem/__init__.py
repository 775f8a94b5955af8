"""vane_dem: an emulator of an Atwood-driven granular vane rheometer.

Two halves share one package:

* :mod:`vane_dem.fluidity` -- the fluidity model of the secular-drift letter
  (Pons et al.), its integrators, closed forms and exact periodic steady state;
* the DEM emulator -- a rigid four-blade vane in a LAMMPS granular packing,
  driven by the torque of a hanging mass modulated by buoyancy.

All quantities are SI inside the package (m, kg, s, Pa, rad, N m).
"""

__version__ = "0.1.0"
