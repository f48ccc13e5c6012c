"""Reflector localization: the thesis's system (3.4) and a more accurate, robust default.

Pure functions of scans: nothing here simulates or imports gymnasium. Entry point:
:class:`ReflectorLocalizer`; building blocks: :func:`extract_reflectors`,
:func:`match_constellation`, :func:`fit_pose_wls`, :func:`thesis_trilateration`.
"""

from .extraction import ExtractionConfig, ExtractionResult, extract_reflectors
from .localizer import LocalizerConfig, ReflectorLocalizer
from .matching import MatchHypothesis, match_constellation, rigid_fit
from .reflector_map import ReflectorMap, ReflectorMapError
from .solvers import FitResult, SolverError, fit_pose_wls, thesis_trilateration
from .types import LocalizationResult, LocalizationStatus, ObservationTable, ReflectorObservation

__all__ = [
    "ExtractionConfig",
    "ExtractionResult",
    "FitResult",
    "LocalizationResult",
    "LocalizationStatus",
    "LocalizerConfig",
    "MatchHypothesis",
    "ObservationTable",
    "ReflectorLocalizer",
    "ReflectorMap",
    "ReflectorMapError",
    "ReflectorObservation",
    "SolverError",
    "extract_reflectors",
    "fit_pose_wls",
    "match_constellation",
    "rigid_fit",
    "thesis_trilateration",
]
