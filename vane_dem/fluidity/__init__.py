"""The fluidity model of the secular-drift letter: models, stresses, integrators, theory."""
