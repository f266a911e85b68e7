"""The application: the Dagster code location (definitions, IO managers, sensors,
automation) and the ``skillbank`` command. Wiring only; the maths lives in ``skillbank``."""
