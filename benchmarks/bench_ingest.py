"""Ingest throughput, messages per second: skillbank's reader beside the generic decoder.

On the same simulated recordings, in one run, median of repeats:
  mcap_ros2   the generic path: ``mcap`` reader + ``mcap_ros2`` DecoderFactory, every
              message decoded into Python objects, then the fields collected
  skillbank   ``read_recording``: chunks cut up with the message indexes, fixed-layout
              CDR decoded with numpy, on the header stamps

    python benchmarks/bench_ingest.py [--recordings 4] [--repeats 3]
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skillbank.home import BUNDLED_PLANS  # noqa: E402
from skillbank.recordings.mcap_io import read_recording  # noqa: E402
from skillbank.sim.plan import expand, load_plan  # noqa: E402
from skillbank.sim.session import simulate_plan  # noqa: E402


def generic(path: Path) -> int:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    n, positions = 0, []
    with open(path, "rb") as f:
        for _, channel, _, ros in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            n += 1
            if channel.topic.endswith("current_pose"):
                p = ros.pose.position
                positions.append((ros.header.stamp.sec, ros.header.stamp.nanosec, p.x, p.y, p.z))
            elif channel.topic.endswith("joint_states"):
                positions.append((list(ros.position), list(ros.velocity), list(ros.effort)))
            else:
                positions.append((ros.wrench.force.x, ros.wrench.torque.z))
    return n


def ours(path: Path) -> int:
    rec = read_recording(path)
    return sum(rec.topics.values())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recordings", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    specs = expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))
    picks = [s for s in specs if s.kind == "skill"][: args.recordings // 2] + [s for s in specs if s.kind == "task"][: args.recordings - args.recordings // 2]
    with tempfile.TemporaryDirectory() as tmp:
        paths = [r.path for r in simulate_plan(picks, Path(tmp), workers=2)]
        results = {}
        for name, fn in (("mcap_ros2", generic), ("skillbank", ours)):
            fn(paths[0])  # warm up imports
            rates = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                n = sum(fn(p) for p in paths)
                rates.append(n / (time.perf_counter() - t0))
            results[name] = statistics.median(rates)
            print(f"  {name:10s} {results[name]:>10,.0f} msg/s   ({n:,} messages in {len(paths)} recordings; runs {', '.join(f'{r:,.0f}' for r in rates)})")
        print(f"  skillbank / mcap_ros2 = {results['skillbank'] / results['mcap_ros2']:.1f}x")


if __name__ == "__main__":
    main()
