"""Reflector localization: the thesis's system (3.4) and a more accurate, robust default.

Pure functions of scans: nothing here simulates or imports gymnasium. Entry point:
:class:`ReflectorLocalizer`; building blocks: :func:`extract_reflectors`,
:func:`match_constellation`, :func:`fit_pose_wls`, :func:`thesis_trilateration`.
"""

from reflex_gym.localization.extraction import (
    ExtractionConfig,
    ExtractionResult,
    extract_reflectors,
)
from reflex_gym.localization.localizer import LocalizerConfig, ReflectorLocalizer
from reflex_gym.localization.matching import MatchHypothesis, match_constellation, rigid_fit
from reflex_gym.localization.reflector_map import ReflectorMap, ReflectorMapError
from reflex_gym.localization.solvers import (
    FitResult,
    SolverError,
    fit_pose_wls,
    thesis_trilateration,
)
from reflex_gym.localization.types import (
    LocalizationResult,
    LocalizationStatus,
    ObservationTable,
    ReflectorObservation,
)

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
