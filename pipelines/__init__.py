"""The Dagster code location (definitions, environment, IO managers, sensors) and, in
``app/``, the application on top of it: the ``skillbank`` command, its in-process runner and
the review web app. Wiring only; the maths lives in ``skillbank``."""
