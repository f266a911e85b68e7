"""The UI path as a user takes it: `skillbank ui` (what `make ui` runs) starts dagster dev
on 127.0.0.1 with the home's persistent instance and the project's dagster.yaml, and the
review page beside it; the asset graph loads through GraphQL, a run launched there
materialises one recording's partition, the UI's asset page shows it in headless
Chromium, and Ctrl-C stops every process that was started."""

import json
import os
import shutil
import subprocess
import time
import urllib.request

import pytest
from conftest import CHROMIUM, DRIVER
from dagster_dev import skillbank_ui, wait

from skillbank.home import REPO_ROOT

PER_RECORDING = ["raw_recording", "trajectories", "preprocessed"]


def graphql(port: int, query: str, variables: dict | None = None) -> dict:
    request = urllib.request.Request(
        f"http://127.0.0.1:{port}/graphql",
        data=json.dumps({"query": query, "variables": variables or {}}).encode(),
        headers={"Content-Type": "application/json"},
    )
    answer = json.loads(urllib.request.urlopen(request, timeout=30).read())
    assert "errors" not in answer, answer
    return answer["data"]


@pytest.mark.slow
def test_the_ui_path_end_to_end(small_session, home, tmp_path):
    # long: the UI path as a user takes it, step after step
    src, specs, results = small_session
    env = {k: v for k, v in os.environ.items() if k != "DAGSTER_HOME"}  # skillbank ui picks the home's own instance
    with skillbank_ui(env, tmp_path / "ui.log") as (proc, port, review_port):
        assert (home.dagster_home / "dagster.yaml").read_text() == (REPO_ROOT / "deploy" / "dagster.yaml").read_text()

        nodes = graphql(port, "{ assetNodes { assetKey { path } } }")["assetNodes"]
        assert {"preprocessed", "segment_proposals", "annotation_decisions"} <= {
            "/".join(n["assetKey"]["path"]) for n in nodes
        }

        # a recording arrives; the sensor registers it as a partition
        (home.raw / "lab").mkdir(parents=True)
        recording = results[0].path
        shutil.copyfile(recording, home.raw / "lab" / recording.name)
        key = specs[0].recording_id
        partitions = (
            '{ partitionSetsOrError(repositorySelector: {repositoryLocationName: "skillbank", '
            'repositoryName: "__repository__"}, pipelineName: "__ASSET_JOB") { ... on PartitionSets '
            "{ results { partitionsOrError { ... on Partitions { results { name } } } } } } }"
        )
        wait(lambda: key in json.dumps(graphql(port, partitions)), 180, "the new partition", proc)

        launched = graphql(
            port,
            """
            mutation($params: ExecutionParams!) { launchRun(executionParams: $params) {
              __typename ... on LaunchRunSuccess { run { runId } } ... on PythonError { message }
              ... on InvalidSubsetError { message } } }""",
            {
                "params": {
                    "selector": {
                        "repositoryLocationName": "skillbank",
                        "repositoryName": "__repository__",
                        "jobName": "__ASSET_JOB",
                        "assetSelection": [{"path": [a]} for a in PER_RECORDING],
                    },
                    "executionMetadata": {"tags": [{"key": "dagster/partition", "value": key}]},
                    "runConfigData": "{}",
                }
            },
        )["launchRun"]
        assert launched["__typename"] == "LaunchRunSuccess", launched
        run_id = launched["run"]["runId"]
        status = f'{{ runOrError(runId: "{run_id}") {{ ... on Run {{ status }} }} }}'
        final = wait(
            lambda: (lambda s: s if s in ("SUCCESS", "FAILURE", "CANCELED") else None)(
                graphql(port, status)["runOrError"]["status"]
            ),
            300,
            "the launched run",
            proc,
        )
        assert final == "SUCCESS"
        assert (home.lake / "preprocessed" / f"{key}.parquet").exists()

        if CHROMIUM and DRIVER:  # what a person sees on the asset's page
            from selenium import webdriver
            from selenium.webdriver.chrome.service import Service

            options = webdriver.ChromeOptions()
            options.binary_location = CHROMIUM
            for flag in (
                "--headless=new",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-dev-shm-usage",
                "--window-size=1400,1000",
            ):
                options.add_argument(flag)
            browser = webdriver.Chrome(service=Service(DRIVER), options=options)
            try:
                browser.get(f"http://127.0.0.1:{port}/assets/preprocessed?view=partitions")
                # the partition listed, counted as materialised (a green dot beside it)
                text = wait(
                    lambda: (lambda t: t if key in t and "Materialized (1)" in t else None)(
                        browser.find_element("tag name", "body").text
                    ),
                    90,
                    "the asset page to show the partition",
                    proc,
                )
                browser.save_screenshot(str(tmp_path / "asset_page.png"))
                assert "preprocessed" in text and "Missing (0)" in text
            finally:
                browser.quit()
    time.sleep(2)
    leftover = subprocess.run(
        ["pgrep", "-f", "--", f"-p {port}|--port {review_port}|--port {port}"], capture_output=True, text=True
    ).stdout.split()
    assert not leftover, f"processes left running: {leftover}"
    # Ctrl-C left dagster dev the time to stop its webserver and daemon (not killed in the middle)
    assert "Dagster services shut down." in (tmp_path / "ui.log").read_text()
    assert (home.dagster_home / "history").is_dir()  # the instance stays: it is not dagster dev's temporary one
