"""Estimators by name: what ``dosoc estimate --estimator``, the benchmarks and ``ekf_node`` build.

Each entry makes an :class:`~dosoc_ros.estimation.estimator.Estimator` from a cell profile
and the filter settings of a Q/R file. Adding an estimator is one module implementing the
interface plus one line here. MI-ELM is not listed: it is fitted on data at benchmark time
and has no parameter file to be built from.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.estimation.baselines.sage_husa import SageHusaEkf
from dosoc_ros.estimation.coulomb import CoulombCounter
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.estimator import Estimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import NoiseModel

Factory = Callable[[CellProfile, FilterConfig], Estimator]


def _theta0(config: FilterConfig) -> FilterConfig:
    """The same bounds and initial covariance with the paper's starting noise theta0."""
    return replace(config, noise=NoiseModel.paper_default())


ESTIMATORS: dict[str, Factory] = {
    "do_ekf": BatchEkf.from_config,
    "ekf": lambda profile, config: BatchEkf.from_config(profile, _theta0(config)),
    "sage_husa": lambda profile, config: SageHusaEkf(profile, _theta0(config)),
    "coulomb": CoulombCounter,
}
#: The default: the EKF with the optimised noise of the Q/R file.
DEFAULT_ESTIMATOR = "do_ekf"
#: What each name is, for help texts and parameter descriptions.
DESCRIPTIONS = {
    "do_ekf": "EKF with the Q/R file's optimised noise (DO-EKF)",
    "ekf": "EKF with the paper's initial noise theta0",
    "sage_husa": "Sage-Husa adaptive EKF started from theta0",
    "coulomb": "Coulomb counting from the same start as the EKF",
}


def make_estimator(name: str, profile: CellProfile, config: FilterConfig) -> Estimator:
    """The estimator called ``name``; an unknown name raises ``ValueError`` listing the known ones."""
    try:
        factory = ESTIMATORS[name]
    except KeyError:
        raise ValueError(f"unknown estimator {name!r}; known: {', '.join(ESTIMATORS)}") from None
    return factory(profile, config)
