"""Segmentation of task demonstrations into skills: change points (``change_points``) and
the proposals a reviewer is shown (``proposals``)."""
