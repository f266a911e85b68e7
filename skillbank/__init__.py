"""skillbank: Learning from Demonstration on a Franka Research 3, as plain Python.

The domain library: simulation, recordings, preprocessing, recognition and segmentation.
It never imports dagster; the orchestration lives in ``assets`` and ``pipelines``.
"""

__version__ = "0.1.0"
