# The Dagster instance of a skillbank home (copied into $SKILLBANK_HOME/dagster/).
# SQLite storage under that folder; see the README for Postgres on a cluster.
telemetry:
  enabled: false
run_monitoring:
  enabled: true
sensors:
  use_threads: false
concurrency:
  runs:
    max_concurrent_runs: 2  # a 2-core machine: more runs only fight for the cores
  pools:
    default_limit: 1  # one step of a pool at a time: the cpu_heavy fits use both cores each
python_logs:
  python_log_level: INFO  # a step's own process prints no DEBUG engine events to the terminal
