"""skillbank: Learning from Demonstration on a Franka Research 3, as plain Python.

The domain library, one package per thing a reader looks for: the robot, simulated
teaching (sim), recordings, learning, segmentation, review, execution and evaluation.
It never imports dagster; the orchestration lives in ``assets`` and ``pipelines``.
"""

__version__ = "0.1.0"
