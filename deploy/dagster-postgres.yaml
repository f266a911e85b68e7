# The Dagster instance of a skillbank home on PostgreSQL: runs, event log, schedules and
# sensor ticks in one database that several machines (or the daemon and the webserver on
# different hosts) share. Every connection value comes from the standard libpq variables,
# so the file itself holds no host and no secret. To use it for a home, copy it over
# $SKILLBANK_HOME/dagster/dagster.yaml (README, "Beyond one machine"). Needs dagster-postgres.
storage:
  postgres:
    postgres_db:
      hostname: {env: PGHOST}
      port: {env: PGPORT}
      username: {env: PGUSER}
      password: {env: PGPASSWORD}
      db_name: {env: PGDATABASE}
      # the driver dagster-postgres installs; SQLAlchemy 2.1 would pick psycopg 3 for postgresql://
      scheme: postgresql+psycopg2
telemetry:
  enabled: false
run_monitoring:
  enabled: true
sensors:
  use_threads: false
# as deploy/dagster.yaml: the database moves, the machine that runs the steps does not
concurrency:
  runs:
    max_concurrent_runs: 2  # a 2-core machine: more runs only fight for the cores
  pools:
    default_limit: 1  # one step of a pool at a time: the cpu_heavy fits use both cores each
