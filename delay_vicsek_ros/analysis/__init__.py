"""Offline and live analysis of delay-Vicsek runs (Secs. IV-VI of the paper).

Pure functions on numpy arrays (NamedTuples out), no ROS, no I/O, no plotting — the plotting
helpers live in :mod:`delay_vicsek_ros.analysis.plots`, which is never imported from here.

* :mod:`.timeseries` — relaxation / decay times, spike period (Sec. IV), streaming statistics and
  batch-means error bars.
* :mod:`.order` — ⟨Φ⟩, susceptibility, Binder cumulant, η_c from a peak or a crossing.
* :mod:`.response` — ⟨κ⟩, (Δκ)², response slope α, P(κ) (Sec. VI).
* :mod:`.signal` — ⟨·⟩_nn averages, signal times T_i, smoothing, dispersion relations, half-plane
  resolution, profiles vs distance (Sec. V).

Bad input raises :class:`AnalysisError` (a ``ValueError``) naming the argument and valid range.
"""
from ._checks import AnalysisError
from .response import (CurvatureStats, GaussianFit, ResponseSlope, antithetic_response,
                       curvature_stats, gaussian_fit, response_slope)
from .signal import (Dispersion, HalfPlanes, LinearFit, NNAverage, PowerLawFit, Profile,
                     diffusive_exponent, dispersion_relation, dispersion_slope, half_plane_masks,
                     initial_distances, nn_average, profile_vs_distance, signal_times,
                     smooth_rates)
from .order import (OrderStats, binder_cumulant, crossing, order_stats, peak_location,
                    susceptibility)
from .timeseries import (BatchMeans, CrossingTime, Equilibration, RunningStats, SpikePeriod,
                         autocovariance, batch_means_error, decay_time, equilibration_time,
                         increment_variance, integrated_time, plateau_value, relaxation_time,
                         spike_period)

__all__ = [
    "AnalysisError",
    # timeseries
    "CrossingTime", "SpikePeriod", "BatchMeans", "RunningStats", "plateau_value",
    "relaxation_time", "decay_time", "spike_period", "batch_means_error", "autocovariance",
    "integrated_time", "increment_variance", "Equilibration", "equilibration_time",
    # order (the flocking transition)
    "OrderStats", "binder_cumulant", "susceptibility", "order_stats", "peak_location", "crossing",
    # response
    "CurvatureStats", "ResponseSlope", "GaussianFit", "curvature_stats", "response_slope",
    "gaussian_fit", "antithetic_response",
    # signal
    "NNAverage", "HalfPlanes", "Dispersion", "Profile", "LinearFit", "PowerLawFit",
    "initial_distances", "half_plane_masks", "nn_average", "signal_times", "smooth_rates",
    "dispersion_relation", "profile_vs_distance", "dispersion_slope", "diffusive_exponent",
]
