"""Robust plane fitting (numpy): LMedS, MSAC and total least squares."""

from .fit import fit_plane, fit_plane_lstsq
from .result import DegenerateFitError, PlaneFit

__all__ = ["DegenerateFitError", "PlaneFit", "fit_plane", "fit_plane_lstsq"]
