# The Dagster instance on Kubernetes: every run in a pod of its own (K8sRunLauncher), the
# instance on PostgreSQL (PG* variables, as deploy/dagster-postgres.yaml), the lake in
# object storage (SKILLBANK_LAKE=s3://...) and the rest of the home on a shared volume.
# Put this file in the ConfigMap named by instance_config_map; the webserver and the daemon
# mount it as $DAGSTER_HOME/dagster.yaml, and so does every run pod. Needs dagster-k8s
# (pip install -c requirements.lock -e ".[k8s]"). The names below (namespace, ConfigMap,
# Secrets, volume claim) are the cluster's: rename them here, not in the code.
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
run_launcher:
  module: dagster_k8s
  class: K8sRunLauncher
  config:
    job_namespace: skillbank
    instance_config_map: skillbank-dagster-instance
    job_image: {env: SKILLBANK_IMAGE}  # the image with this repository installed
    image_pull_policy: IfNotPresent
    # required by the launcher although its schema says optional; run pods call no Kubernetes API
    service_account_name: default
    # the home is the shared volume below; the compiled kernels are kept on it too (keyed by
    # CPU, written atomically), so a new pod does not compile them again. A name without a
    # value is copied from the daemon's environment (it must be set there).
    env_vars:
      - SKILLBANK_HOME=/skillbank
      - NUMBA_CACHE_DIR=/skillbank/cache/numba
      - SKILLBANK_CACHE_DIR=/skillbank/cache/skillbank
      - SKILLBANK_LAKE
      - PGHOST
      - PGPORT
      - PGUSER
      - PGDATABASE
    # PGPASSWORD, and AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY (AWS_ENDPOINT_URL for a non-AWS store)
    env_secrets: [skillbank-postgres, skillbank-object-store]
    # the home (inbox, registry.json, annotations, models) is one volume every pod shares
    volumes:
      - name: skillbank-home
        persistentVolumeClaim: {claimName: skillbank-home}
    volume_mounts:
      - name: skillbank-home
        mount_path: /skillbank
    # two cores per run: a run's steps (and a cpu_heavy fit) use the cores of their own pod
    resources:
      requests: {cpu: "2", memory: 4Gi}
      limits: {memory: 8Gi}
    fail_pod_on_run_failure: true
# step logs on the shared volume: a run pod's own disk goes with the pod
compute_logs:
  module: dagster._core.storage.local_compute_log_manager
  class: LocalComputeLogManager
  config:
    base_dir: /skillbank/dagster/compute_logs
telemetry:
  enabled: false
run_monitoring:
  enabled: true
  start_timeout_seconds: 300  # pulling the image onto a new node takes a while
sensors:
  use_threads: false
# the same settings as on one machine, sized for pods that bring their own cores
concurrency:
  runs:
    max_concurrent_runs: 8  # eight run pods at a time, 16 cores requested
  pools:
    default_limit: 2  # cpu_heavy (the classifier fit): two at a time in the cluster
