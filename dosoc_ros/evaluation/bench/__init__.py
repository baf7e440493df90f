"""``dosoc bench``: speed and scale figures, each the median and spread over repeats.

One module per measurement (EKF step, residual inference, offline pipeline, ``train qr``,
ROS end to end), :mod:`~dosoc_ros.evaluation.bench.suite` runs them in order and
:mod:`~dosoc_ros.evaluation.bench.report` writes the JSON and Markdown with the targets and the paper's
figures beside. Figures are printed and recorded, never asserted: timings on a shared machine
depend on its load.
"""
