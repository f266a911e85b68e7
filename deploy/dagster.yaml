# The Dagster instance of a skillbank home (copied into $SKILLBANK_HOME/dagster/).
# SQLite storage under that folder; see the README for Postgres on a cluster.
telemetry:
  enabled: false
run_coordinator:
  module: dagster.core.run_coordinator
  class: QueuedRunCoordinator
  config:
    max_concurrent_runs: 2  # a 2-core machine: more runs only fight for the cores
run_monitoring:
  enabled: true
sensors:
  use_threads: false
