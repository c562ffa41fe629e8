"""Analytic results of the paper, checked against numerics (no ROS, no I/O except the plots).

* :mod:`.mean_field` — the exactly solvable mean-field model of the Appendix (Eqs. A1-A2):
  the reduced equation (MeanOrientation), exact ⟨κ⟩, Var κ and autocovariances, the paper's
  printed formulas for comparison.
* :mod:`.mean_field_simulation` — its compiled iteration (Monte Carlo) and batch statistics.
* :mod:`.saturation` — the law a τ/(τ+b) of the variance and its fit (shared with the
  simulation analyses).
* :mod:`.dispersion` — the spin-wave dispersion relation (Eqs. transEQ, omk) via Lambert W.
* :mod:`.analytical_model` — the data of Fig. 9; :mod:`.plotting` — its figure (Agg, PNG).

What the paper gets right and wrong is summarised in ``NOTES.md`` next to this file.
"""
from .analytical_model import AnalyticalModelResult, analytical_model
from .dispersion import (DispersionCurves, SpinWaveParams, critical_wavenumber,
                         dispersion_curves, dispersion_relation, dispersion_tau0,
                         effective_diffusivity, group_velocity, paper_dispersion_tau0,
                         phase_velocity, transcendental_residual)
from .mean_field import (ReducedEquation, curvature_autocovariance, curvature_mean,
                         curvature_variance, curvature_variance_matrix_form, default_burn_in,
                         mean_orientation_equation, noise_variance, paper_curvature_mean,
                         paper_curvature_variance, paper_r_matrix, paper_stationary_matrix,
                         relaxation_time, stationary_matrix, transition_matrix,
                         variance_r_matrix)
from .mean_field_simulation import (CurvatureStatistics, curvature_statistics,
                                    mean_field_curvature_from_noise, simulate_mean_field,
                                    simulate_mean_orientation)
from .plotting import plot_analytical_model, plot_dispersion
from .saturation import SaturationFit, fit_saturation, saturation_model

__all__ = [
    # mean field
    "simulate_mean_field", "simulate_mean_orientation", "mean_field_curvature_from_noise",
    "curvature_statistics", "CurvatureStatistics", "mean_orientation_equation",
    "ReducedEquation", "noise_variance", "curvature_mean", "curvature_variance",
    "curvature_autocovariance", "curvature_variance_matrix_form", "variance_r_matrix",
    "transition_matrix", "stationary_matrix", "relaxation_time", "default_burn_in",
    "paper_curvature_mean", "paper_curvature_variance", "paper_r_matrix",
    "paper_stationary_matrix",
    # the saturation law
    "SaturationFit", "fit_saturation", "saturation_model",
    # Fig. 9
    "analytical_model", "AnalyticalModelResult", "plot_analytical_model",
    # dispersion
    "SpinWaveParams", "dispersion_relation", "transcendental_residual", "dispersion_tau0",
    "paper_dispersion_tau0", "group_velocity", "phase_velocity", "effective_diffusivity",
    "critical_wavenumber", "dispersion_curves", "DispersionCurves", "plot_dispersion",
]
