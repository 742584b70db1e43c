"""Response surfaces for physical data (aero, wind): seed Sec. IV, VI.A-B.

* `aero_data`: expensive aero data sources (`AnalyticAeroSource`, `TableAeroSource`, `CallableAeroSource`,
  `CachedAeroSource`).
* `sampling`: `lhs_samples`, the Latin-hypercube initial design.
* `kriging`: SMT Kriging fits, closed-form LOO SCVR (seed eq. 11), `tune_kriging`, `KrigingPredictor`.
* `likelihood`: SMT's reduced likelihood with its gradient (`ReducedLikelihood`) and the L-BFGS-B search of the
  hyperparameters (`LikelihoodLBFGS`).
* `kriging_aero`: `AeroSurrogate` (shared, retrainable in place) and `KrigingAeroComp`.
* `user_sources`: the user's aero code, `PythonAeroSource` (``source = "python"``) and `CommandAeroSource`
  (``source = "command"``, one external run per sample), `AeroSampleError`, `CodeNotAllowed`.
* `source_aero`: `SourceAeroComp`, a source's exact functions as the aero model (``aero = "source"``).
* `wind`: `KrigingWindProfile`, Kriging wind speed/direction vs altitude (a components.wind WindProfile).
"""
from mdo_ascent.surrogates.aero_data import (AeroDataSource, AnalyticAeroSource, CachedAeroSource,
                                             CallableAeroSource, TableAeroSource, read_aero_csv)
from mdo_ascent.surrogates.kriging import (CandidateScore, KrigingPredictor, TuningResult, fit_kriging,
                                           loo_closed_form, loo_refit, loo_scvr, tune_kriging)
from mdo_ascent.surrogates.kriging_aero import AeroSurrogate, KrigingAeroComp, saturate
from mdo_ascent.surrogates.sampling import AERO_BOUNDS, AERO_INITIAL_SAMPLES, lhs_samples
from mdo_ascent.surrogates.wind import KrigingWindProfile
from mdo_ascent.surrogates.user_sources import (AeroSampleError, CodeNotAllowed, CommandAeroSource,
                                                PythonAeroSource)

__all__ = ["AeroDataSource", "AnalyticAeroSource", "CachedAeroSource", "CallableAeroSource", "TableAeroSource",
           "read_aero_csv",
           "CandidateScore", "KrigingPredictor", "TuningResult", "fit_kriging", "loo_closed_form",
           "loo_refit", "loo_scvr", "tune_kriging", "AeroSurrogate", "KrigingAeroComp", "saturate",
           "AERO_BOUNDS", "AERO_INITIAL_SAMPLES", "lhs_samples", "KrigingWindProfile",
           "AeroSampleError", "CodeNotAllowed", "CommandAeroSource", "PythonAeroSource"]
