"""Beyond one machine, without code changes: the Dagster instance on a real PostgreSQL
server started here (deploy/dagster-postgres.yaml), the lake in an S3-compatible object
store run here (moto; SKILLBANK_LAKE=s3://...), and deploy/dagster-k8s.yaml checked
against dagster-k8s's run launcher, down to the Kubernetes Job it would submit. No
Kubernetes cluster is run: the Job goes to a stand-in for the API."""

import io
import logging
import os
import secrets
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import dagster as dg
import pandas as pd
import pytest
import yaml

from skillbank.home import REPO_ROOT

DEPLOY = REPO_ROOT / "deploy"
PER_RECORDING = ("raw_recording", "trajectories", "preprocessed")
BUCKET = "skillbank-test"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def two_recordings(small_session, home) -> list[str]:
    """A library recording and a task of the small session, copied into ``home``'s raw/."""
    _, specs, results = small_session
    pairs = list(zip(specs, results))
    chosen = [p for p in pairs if p[0].role == "library"][:1] + [p for p in pairs if p[0].kind == "task"][:1]
    (home.raw / "small").mkdir(parents=True)
    for _, result in chosen:
        shutil.copyfile(result.path, home.raw / "small" / result.path.name)
    return sorted(spec.recording_id for spec, _ in chosen)


def materialise(home, instance) -> list[dg.ExecuteInProcessResult]:
    """What `skillbank run` starts with: register the recordings, their per-recording assets
    in one run, then the catalogue of all of them."""
    from pipelines.app.runner import QUIET, register
    from pipelines.definitions import defs

    register(instance, home)
    keys = instance.get_dynamic_partitions("recordings")
    job = defs.resolve_implicit_global_asset_job_def()
    per_recording = job.execute_in_process(
        instance=instance,
        asset_selection=[dg.AssetKey(a) for a in PER_RECORDING],
        run_config=QUIET,
        tags={"dagster/asset_partition_range_start": keys[0], "dagster/asset_partition_range_end": keys[-1]},
    )
    catalogue = job.execute_in_process(
        instance=instance, asset_selection=[dg.AssetKey("raw_recordings")], run_config=QUIET
    )
    return [per_recording, catalogue]


def test_the_integration_libraries_move_in_lock_step_with_dagster():
    from importlib.metadata import version

    # dagster 1.13.N goes with its libraries 0.29.N; a lone upgrade resolves old, broken releases
    core = version("dagster").split(".")
    for package in ("dagster-postgres", "dagster-k8s"):
        assert version(package) == f"0.{int(core[1]) + 16}.{core[2]}", package


# --- PostgreSQL -------------------------------------------------------------------------

PG_BINS = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))


@pytest.fixture(scope="module")
def postgres():
    """A PostgreSQL server of this module's own on a free localhost port: its PG* variables."""
    # long: a real PostgreSQL server started, yielded and stopped: one life cycle read top to bottom
    if not PG_BINS:
        pytest.skip("the PostgreSQL server is not installed (Debian: apt-get install postgresql)")
    bin_dir = PG_BINS[-1].parent
    # initdb refuses to run as root: the server runs as the postgres user, in a folder it owns
    as_postgres = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
    folder = Path(tempfile.mkdtemp(prefix="skillbank-pg-"))
    password = secrets.token_hex(12)
    (folder / "password").write_text(password)
    if as_postgres:
        for path in (folder, folder / "password"):
            shutil.chown(path, "postgres", "postgres")
    data, port = folder / "data", free_port()

    def pg(*args, env=None):
        done = subprocess.run(args, capture_output=True, text=True, env=env, timeout=60)
        if done.returncode != 0:
            raise RuntimeError(f"{args[0]} failed: {done.stdout}{done.stderr}")

    pg(
        *as_postgres,
        bin_dir / "initdb",
        "-D",
        data,
        "-U",
        "skillbank",
        f"--pwfile={folder / 'password'}",
        "--auth=scram-sha-256",
        "--encoding=UTF8",
        "--locale=C",
    )
    pg(
        *as_postgres,
        bin_dir / "pg_ctl",
        "-D",
        data,
        "-l",
        folder / "server.log",
        "-w",
        "-t",
        "60",
        "start",
        "-o",
        f"-p {port} -k {folder} -c listen_addresses=127.0.0.1",
    )
    env = {
        "PGHOST": "127.0.0.1",
        "PGPORT": str(port),
        "PGUSER": "skillbank",
        "PGPASSWORD": password,
        "PGDATABASE": "dagster",
    }
    try:
        pg(bin_dir / "createdb", "dagster", env={**os.environ, **env})
        yield env
    finally:
        subprocess.run(
            [*as_postgres, bin_dir / "pg_ctl", "-D", data, "-m", "fast", "-w", "stop"], capture_output=True, timeout=60
        )
        shutil.rmtree(folder, ignore_errors=True)


def test_the_instance_on_postgres_holds_the_runs_of_the_pipeline(postgres, small_session, home, monkeypatch):
    import psycopg2
    from dagster_postgres import PostgresEventLogStorage, PostgresRunStorage, PostgresScheduleStorage

    from pipelines.environment import prepare_dagster_home

    for name, value in postgres.items():
        monkeypatch.setenv(name, value)
    monkeypatch.setenv("DAGSTER_HOME", "")  # restored after the test: prepare_dagster_home sets it
    keys = two_recordings(small_session, home)
    # what an operator does: the yaml goes into the home's instance folder, no code changes
    home.dagster_home.mkdir()
    shutil.copyfile(DEPLOY / "dagster-postgres.yaml", home.dagster_home / "dagster.yaml")
    prepare_dagster_home(home)
    assert (home.dagster_home / "dagster.yaml").read_text() == (
        DEPLOY / "dagster-postgres.yaml"
    ).read_text()  # kept, not re-seeded

    with dg.DagsterInstance.get() as instance:
        assert isinstance(instance.run_storage, PostgresRunStorage)
        assert isinstance(instance.event_log_storage, PostgresEventLogStorage)
        assert isinstance(instance.schedule_storage, PostgresScheduleStorage)
        concurrency = instance.get_concurrency_config()
        assert concurrency.run_queue_config.max_concurrent_runs == 2 and concurrency.pool_config.default_pool_limit == 1
        # the training step's pool gets the default limit, kept in Postgres
        instance.event_log_storage.initialize_concurrency_limit_to_default("cpu_heavy")
        assert instance.event_log_storage.get_concurrency_info("cpu_heavy").slot_count == 1

        results = materialise(home, instance)
        assert all(r.success for r in results)
        run_ids = {r.run_id for r in results}

    # another process (another machine) reading the same database sees the same history
    with dg.DagsterInstance.from_config(str(home.dagster_home)) as other:
        assert {r.run_id: r.status for r in other.get_runs()} == {i: dg.DagsterRunStatus.SUCCESS for i in run_ids}
        assert sorted(other.get_dynamic_partitions("recordings")) == keys
        for asset in PER_RECORDING:
            assert other.get_materialized_partitions(dg.AssetKey(asset)) == set(keys), asset
        assert other.get_latest_materialization_event(dg.AssetKey("raw_recordings")).run_id in run_ids

    with psycopg2.connect() as connection, connection.cursor() as cursor:  # libpq reads the PG* variables
        cursor.execute("select table_name from information_schema.tables where table_schema = 'public'")
        tables = {row[0] for row in cursor.fetchall()}
        assert {
            "runs",
            "event_logs",
            "asset_keys",
            "dynamic_partitions",
            "instigators",
            "job_ticks",
            "concurrency_limits",
        } <= tables
        cursor.execute("select run_id, status from runs")
        assert dict(cursor.fetchall()) == {i: "SUCCESS" for i in run_ids}
        cursor.execute("select count(*) from event_logs where dagster_event_type = 'ASSET_MATERIALIZATION'")
        assert cursor.fetchone()[0] == len(PER_RECORDING) * len(keys) + 1


# --- the lake in object storage ---------------------------------------------------------


@pytest.fixture
def s3(tmp_path, monkeypatch):
    """An S3 endpoint on localhost (moto) with an empty bucket; AWS_* point at it, and at no
    credentials or config of the machine's."""
    import boto3
    from moto.server import ThreadedMotoServer
    from s3fs import S3FileSystem

    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # one line per request otherwise
    port = free_port()
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    for name in ("AWS_PROFILE", "AWS_SESSION_TOKEN", "AWS_ENDPOINT_URL_S3"):
        monkeypatch.delenv(name, raising=False)
    for name, value in {
        "AWS_ACCESS_KEY_ID": "test",
        "AWS_SECRET_ACCESS_KEY": "test",
        "AWS_DEFAULT_REGION": "us-east-1",
        "AWS_ENDPOINT_URL": f"http://127.0.0.1:{port}",  # botocore (under s3fs) reads it
        "AWS_CONFIG_FILE": str(tmp_path / "none"),
        "AWS_SHARED_CREDENTIALS_FILE": str(tmp_path / "none"),
    }.items():
        monkeypatch.setenv(name, value)
    client = boto3.client("s3")
    client.create_bucket(Bucket=BUCKET)
    try:
        yield client
    finally:
        S3FileSystem.clear_instance_cache()  # its clients talk to this server only
        server.stop()


def objects(client, prefix="") -> dict[str, bytes]:
    listed = client.list_objects_v2(Bucket=BUCKET, Prefix=prefix).get("Contents", [])
    return {o["Key"]: client.get_object(Bucket=BUCKET, Key=o["Key"])["Body"].read() for o in listed}


def test_the_lake_in_object_storage_holds_the_same_tables(s3, small_session, home, monkeypatch):
    from skillbank.home import Home
    from skillbank.io import read_table

    keys = two_recordings(small_session, home)
    with dg.instance_for_test() as instance:
        assert all(r.success for r in materialise(home, instance))  # lake/ in the home first, to compare
    local = home.lake
    monkeypatch.setenv("SKILLBANK_LAKE", f"s3://{BUCKET}/lake")
    with dg.instance_for_test() as instance:
        assert all(r.success for r in materialise(home, instance))  # trajectories and the catalogue read from S3

    stored = objects(s3)
    expected = {f"lake/{a}/{k}.parquet" for a in PER_RECORDING for k in keys} | {"lake/raw_recordings.parquet"}
    assert set(stored) == expected
    for key, data in stored.items():
        pd.testing.assert_frame_equal(
            pd.read_parquet(io.BytesIO(data)), pd.read_parquet(local / key.removeprefix("lake/"))
        )
    # the reader helper: a table, and a folder of partitions at once (what analysts do)
    lake = Home.from_env().lake
    assert lake.protocol == "s3"
    pd.testing.assert_frame_equal(
        read_table(lake / "raw_recordings.parquet"), pd.read_parquet(local / "raw_recordings.parquet")
    )
    together = read_table(lake / "preprocessed", columns=["recording_id", "t", "x"])
    assert sorted(together["recording_id"].unique()) == keys
    assert len(together) == sum(len(pd.read_parquet(local / "preprocessed" / f"{k}.parquet")) for k in keys)


def test_lake_bytes_are_written_whole_and_read_back_local_and_remote(s3, tmp_path):
    from upath import UPath

    from skillbank.home import Home
    from skillbank.io import read_table, write_lake_bytes

    table = pd.DataFrame({"recording_id": ["a", "b"], "t": [0.0, 0.01]})
    buffer = io.BytesIO()
    table.to_parquet(buffer, index=False)
    for lake in (Home(tmp_path).lake, Home(tmp_path, f"s3://{BUCKET}/elsewhere").lake):
        written = write_lake_bytes(lake / "t" / "one.parquet", buffer.getvalue())
        assert written == lake / "t" / "one.parquet" and isinstance(written, UPath)
        pd.testing.assert_frame_equal(read_table(written), table)
        pd.testing.assert_frame_equal(read_table(lake / "t", columns=["t"]), table[["t"]])
    assert [p.name for p in (tmp_path / "lake" / "t").iterdir()] == ["one.parquet"]  # no temporary file left behind
    assert list(objects(s3, "elsewhere/")) == ["elsewhere/t/one.parquet"]


def test_review_works_on_a_lake_in_object_storage(s3, tmp_path, monkeypatch):
    """The review queue, a proposal, a decision checked against the lake and taken in, and
    the review page's library: all read from S3; a proposal another process puts there
    later is seen at once (no cached listing)."""
    from test_annotations import REC, write_proposal

    from pipelines.app.review_app import _library_table, _recognised_counts
    from skillbank.home import Home
    from skillbank.io import write_lake_bytes
    from skillbank.review.queue import Review
    from skillbank.review.store import intake

    monkeypatch.setenv("SKILLBANK_HOME", str(tmp_path / "home"))
    monkeypatch.setenv("SKILLBANK_LAKE", f"s3://{BUCKET}/lake")
    home = Home.from_env()
    made = tmp_path / "made"  # the tables as the segmentation asset writes them, then put into the bucket
    write_proposal(made)
    pd.DataFrame(
        {
            "template_id": ["t1"],
            "skill": ["line_px"],
            "source": ["simulated:p/expert"],
            "x": [[0.0, 1.0]],
            "y": [[0.0, 0.0]],
            "z": [[0.0, 0.0]],
        }
    ).to_parquet(made / "skill_library.parquet")
    for path in made.rglob("*.parquet"):
        write_lake_bytes(home.lake / path.relative_to(made).as_posix(), path.read_bytes())
    assert not (home.root / "lake").exists()

    review = Review(home)
    (waiting,) = review.queue()
    assert waiting["recording_id"] == REC and waiting["status"] == "waiting"
    shown = review.show(REC)
    assert [s["skill"] for s in shown["segments"]] == ["line_px", "circle_cw"] and shown["library"] == ["line_px"]
    assert _library_table(home)["template_id"].tolist() == ["t1"] and _recognised_counts(home) == {
        "line_px": 1,
        "circle_cw": 1,
    }

    review.label(REC, 1, "line_px", reviewer="anna", shown=shown["proposal_id"])
    kept, refused = intake(review.folders, home.lake)
    assert len(kept) == 1 and refused == {} and review.status(REC) == "reviewed"

    other = "demo-task-02"
    write_proposal(made, rec=other)
    for name in ("segment_proposals", "segment_predictions"):
        s3.put_object(
            Bucket=BUCKET, Key=f"lake/{name}/{other}.parquet", Body=(made / name / f"{other}.parquet").read_bytes()
        )
    assert [r["recording_id"] for r in review.queue()] == [other]


# --- Kubernetes -------------------------------------------------------------------------


def k8s_config() -> dict:
    return yaml.safe_load((DEPLOY / "dagster-k8s.yaml").read_text())


def test_every_yaml_is_a_valid_instance_that_limits_runs_and_the_training_pool():
    from dagster._core.instance.config import dagster_instance_config

    from pipelines.definitions import defs

    pools = {a.op.pool for a in defs.assets if getattr(a, "op", None) is not None and a.op.pool}
    assert pools == {"cpu_heavy"}  # the training steps; pools.default_limit is the limit of every pool
    configs = {}
    for name in ("dagster.yaml", "dagster-postgres.yaml", "dagster-k8s.yaml"):
        configs[name], _ = dagster_instance_config(str(DEPLOY), name)  # raises on a key dagster does not know
        assert set(configs[name]["concurrency"]) == {"runs", "pools"}, name
        assert (
            configs[name]["concurrency"]["runs"]["max_concurrent_runs"] > 0
            and configs[name]["concurrency"]["pools"]["default_limit"] > 0
        )
    assert configs["dagster-k8s.yaml"]["storage"] == configs["dagster-postgres.yaml"]["storage"]
    assert (
        configs["dagster-k8s.yaml"]["run_launcher"]["class"] == "K8sRunLauncher"
        and "run_launcher" not in configs["dagster-postgres.yaml"]
    )


def test_the_k8s_run_launcher_accepts_the_yaml_and_builds_one_job_per_run(postgres, tmp_path, monkeypatch):
    """The yaml's instance on the real Postgres, its K8sRunLauncher built from the yaml (only
    the connection to a cluster swapped for a kubeconfig that is never contacted), and a run
    launched: the Job it submits is captured instead of created."""
    # long: one launcher, its YAML and the job it builds, checked field by field
    from dagster._config import process_config
    from dagster._core.definitions.reconstruct import ReconstructableJob, ReconstructableRepository
    from dagster._core.instance.ref import InstanceRef
    from dagster._core.launcher import LaunchRunContext
    from dagster_k8s import K8sRunLauncher

    for name, value in {
        **postgres,
        "SKILLBANK_IMAGE": "registry.example/skillbank:1",
        "SKILLBANK_LAKE": "s3://lab-bucket/lake",
    }.items():
        monkeypatch.setenv(name, value)
    launcher_config = k8s_config()["run_launcher"]["config"]
    checked = process_config(K8sRunLauncher.config_type(), launcher_config)
    assert checked.success, checked.errors
    assert not process_config(
        K8sRunLauncher.config_type(), {**launcher_config, "job_namspace": "x"}
    ).success  # a typo is refused

    kubeconfig = tmp_path / "kubeconfig"
    kubeconfig.write_text(
        yaml.safe_dump(
            {
                "apiVersion": "v1",
                "kind": "Config",
                "current-context": "none",
                "clusters": [{"name": "none", "cluster": {"server": "https://127.0.0.1:9"}}],
                "users": [{"name": "none", "user": {"token": "none"}}],
                "contexts": [{"name": "none", "context": {"cluster": "none", "user": "none"}}],
            }
        )
    )
    launcher_block = {**k8s_config()["run_launcher"]}
    launcher_block["config"] = {**launcher_config, "load_incluster_config": False, "kubeconfig_file": str(kubeconfig)}
    ref = InstanceRef.from_dir(
        str(tmp_path),
        config_dir=str(DEPLOY),
        config_filename="dagster-k8s.yaml",
        overrides={
            "run_launcher": launcher_block,
            "compute_logs": {
                "module": "dagster._core.storage.local_compute_log_manager",
                "class": "LocalComputeLogManager",
                "config": {"base_dir": str(tmp_path / "logs")},
            },
        },
    )  # not /skillbank on this machine
    submitted = []
    with dg.DagsterInstance.from_ref(ref) as instance:
        launcher = instance.run_launcher
        assert isinstance(launcher, K8sRunLauncher)
        monkeypatch.setattr(
            launcher._api_client,
            "create_namespaced_job_with_retries",
            lambda body, namespace: submitted.append((namespace, body)),
        )
        from pipelines.definitions import defs

        job_def = defs.resolve_implicit_global_asset_job_def()
        origin = ReconstructableJob(
            ReconstructableRepository.for_module("pipelines.definitions", "defs", str(REPO_ROOT)), job_def.name
        )
        run = instance.create_run_for_job(
            job_def, job_code_origin=origin.get_python_origin(), asset_selection={dg.AssetKey("raw_recordings")}
        )
        launcher.launch_run(LaunchRunContext(dagster_run=run, workspace=None))

    ((namespace, job),) = submitted
    assert namespace == "skillbank"
    pod = job.spec.template.spec
    (container,) = pod.containers
    assert container.image == "registry.example/skillbank:1" and pod.service_account_name == "default"
    env = {e.name: e.value for e in container.env}
    assert env["SKILLBANK_HOME"] == "/skillbank" and env["NUMBA_CACHE_DIR"].startswith(
        "/skillbank/"
    )  # on the shared volume
    assert env["SKILLBANK_LAKE"] == "s3://lab-bucket/lake" and env["PGHOST"] == "127.0.0.1" and "PGPASSWORD" not in env
    assert [s.secret_ref.name for s in container.env_from] == ["skillbank-postgres", "skillbank-object-store"]
    assert [(m.name, m.mount_path) for m in container.volume_mounts if m.name == "skillbank-home"] == [
        ("skillbank-home", "/skillbank")
    ]
    assert any(
        v.persistent_volume_claim and v.persistent_volume_claim.claim_name == "skillbank-home" for v in pod.volumes
    )
    assert container.resources.requests == {"cpu": "2", "memory": "4Gi"}
    assert run.run_id in " ".join(container.args) and "execute_run" in container.args  # the pod runs this one run
