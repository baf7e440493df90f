"""The files a live DO-EKF starts from: cell profile, Q/R file and pack file, checked together.

A missing, corrupt or mismatched file raises :class:`~dosoc_ros.files.FileFormatError`
naming the file, so a node refuses to start with that one line. Relative paths resolve in
the working directory, then in the package share (:func:`dosoc_ros.paths.resolve`).
"""

from __future__ import annotations

from dosoc_ros.cell.pack import PackSpec, load_pack_file
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.estimation.pipeline import Pipeline, load_pipeline
from dosoc_ros.estimation.registry import DEFAULT_ESTIMATOR
from dosoc_ros.files import FileFormatError, load_yaml_mapping
from dosoc_ros.paths import resolve


def load_filter_files(cell_file: str, qr_file: str, estimator: str = DEFAULT_ESTIMATOR) -> Pipeline:
    """Profile and Q/R file (empty: the paper's theta0) as a filter-only pipeline of ``estimator``.

    A Q/R file records the profile it was optimised with (``cell_profile``); when that file
    can be read and its profile name differs from ``cell_file``'s, the pair is refused.
    """
    cell_path = resolve(cell_file)
    qr_path = resolve(qr_file) if qr_file else None
    pipeline = load_pipeline(str(cell_path), str(qr_path) if qr_path else None, estimator=estimator)
    if qr_path is not None:
        fitted_for = load_yaml_mapping(qr_path, "Q/R file").get("cell_profile")
        if isinstance(fitted_for, str) and resolve(fitted_for).is_file():
            expected = CellProfile.load(resolve(fitted_for)).name
            if expected != pipeline.profile.name:
                raise FileFormatError(
                    f"Q/R file {qr_path} was optimised for cell profile {fitted_for!r} "
                    f"(name {expected!r}), but cell_file {cell_path} is {pipeline.profile.name!r}"
                )
    return pipeline


def load_pack(pack_file: str, cell_file: str, n_cells: int, pipeline: Pipeline) -> PackSpec:
    """The cells: the pack file's (its count must match ``n_cells`` unless that is 1), else
    ``n_cells`` identical cells of the pipeline's profile."""
    if not pack_file:
        return PackSpec.uniform(pipeline.profile, n_cells)
    pack = load_pack_file(resolve(pack_file), default_cell_file=cell_file)
    if n_cells not in (1, pack.n_cells):
        raise FileFormatError(
            f"pack file {resolve(pack_file)}: field cells lists {pack.n_cells} cells, "
            f"parameter n_cells is {n_cells}"
        )
    return pack
