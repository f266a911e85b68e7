"""Sensors: new recording files become partitions, and a run describes them."""


import dagster as dg

from assets.partitions import recordings
from assets.raw import raw_recording
from assets.resources import SkillbankHome

BATCH = 200  # recordings per run: one run's start-up is paid per batch, not per file


def new_recording_requests(found: list[str], known: set[str]) -> tuple[list[str], list[dg.RunRequest]]:
    """Keys to add and one run request per batch of them (a contiguous range once added)."""
    new = [k for k in found if k not in known]
    requests = []
    for i in range(0, len(new), BATCH):
        batch = new[i : i + BATCH]
        if len(batch) == 1:
            requests.append(dg.RunRequest(partition_key=batch[0], run_key=f"raw:{batch[0]}", asset_selection=[raw_recording.key]))
        else:
            requests.append(
                dg.RunRequest(
                    run_key=f"raw:{batch[0]}..{batch[-1]}:{len(batch)}",
                    asset_selection=[raw_recording.key],
                    tags={
                        "dagster/asset_partition_range_start": batch[0],
                        "dagster/asset_partition_range_end": batch[-1],
                    },
                )
            )
    return new, requests


@dg.sensor(
    name="recordings_sensor",
    target=[raw_recording],
    minimum_interval_seconds=30,
    default_status=dg.DefaultSensorStatus.RUNNING,
    description="Registers every new MCAP file under SKILLBANK_HOME/raw and inbox as a partition.",
)
def recordings_sensor(context: dg.SensorEvaluationContext, home: SkillbankHome):
    found = list(home.recordings())
    known = set(context.instance.get_dynamic_partitions(recordings.name))
    new, requests = new_recording_requests(found, known)
    if not new:
        return dg.SkipReason(f"no new recordings ({len(found)} known)")
    return dg.SensorResult(dynamic_partitions_requests=[recordings.build_add_request(new)], run_requests=requests)
