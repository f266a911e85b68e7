"""MCAP throughput, messages per second: skillbank's reader and writer beside the libraries'.

On the same simulated recordings, in one run, median of repeats:
  read   mcap_ros2   the generic path: ``mcap`` reader + ``mcap_ros2`` DecoderFactory, every
                     message decoded into Python objects, then the fields collected
         skillbank   ``read_recording``: chunks cut up with the message indexes,
                     fixed-layout CDR decoded with numpy, on the header stamps
  write  mcap        ``mcap.writer.Writer.add_message`` per message (same CDR bytes, zstd)
         skillbank   ``encode_recording``: whole chunks built with numpy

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
from skillbank.recordings.bag import read_recording  # noqa: E402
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
    picks = [s for s in specs if s.kind == "skill"][: args.recordings // 2] + [s for s in specs if s.kind == "task"][
        : args.recordings - args.recordings // 2
    ]
    with tempfile.TemporaryDirectory() as tmp:
        paths = [r.path for r in simulate_plan(picks, Path(tmp), workers=2)]
        results = {}
        print("read")
        for name, fn in (("mcap_ros2", generic), ("skillbank", ours)):
            fn(paths[0])  # warm up imports
            rates = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                n = sum(fn(p) for p in paths)
                rates.append(n / (time.perf_counter() - t0))
            results[name] = statistics.median(rates)
            print(
                f"  {name:10s} {results[name]:>10,.0f} msg/s   ({n:,} messages in {len(paths)} recordings; "
                f"runs {', '.join(f'{r:,.0f}' for r in rates)})"
            )
        print(f"  skillbank / mcap_ros2 = {results['skillbank'] / results['mcap_ros2']:.1f}x")
        write(read_recording(paths[-1]), args.repeats)


def write(rec, repeats: int) -> None:
    import io

    from mcap.writer import CompressionType, Writer

    from skillbank.recordings import cdr, ros2
    from skillbank.recordings.bag import _layouts, encode_recording
    from skillbank.recordings.state import RobotStateLog

    s = rec.state
    log = RobotStateLog(
        t=s.t,
        tcp_position=s.tcp_position,
        tcp_orientation=s.tcp_orientation,
        q=s.q,
        dq=s.dq,
        tau=s.tau,
        wrench=s.wrench,
    )
    stamps = rec.stamp_ns
    cols = {
        ros2.JOINT_STATES: {"position": s.q, "velocity": s.dq, "effort": s.tau},
        ros2.CURRENT_POSE: {"position": s.tcp_position, "orientation": s.tcp_orientation},
        ros2.EXTERNAL_WRENCH: {"force": s.wrench[:, :3], "torque": s.wrench[:, 3:]},
    }
    payloads = {
        t: [bytes(r) for r in lay.encode({**cdr.stamp_columns(stamps), **cols[t]})] for t, lay in _layouts().items()
    }

    def library_writer():
        w = Writer(io.BytesIO(), chunk_size=256 * 1024, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="bench")
        ids = {
            t: w.register_channel(
                t, "cdr", w.register_schema(ros2.TOPIC_TYPES[t], "ros2msg", ros2.SCHEMAS[ros2.TOPIC_TYPES[t]])
            )
            for t in payloads
        }
        for k, stamp in enumerate(stamps.tolist()):
            for t in payloads:
                w.add_message(ids[t], log_time=stamp, data=payloads[t][k], publish_time=stamp, sequence=k)
        w.finish()

    n = 3 * len(stamps)
    rates = {}
    for name, fn in (("mcap", library_writer), ("skillbank", lambda: encode_recording(log, int(stamps[0])))):
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            walls.append(time.perf_counter() - t0)
        rates[name] = n / statistics.median(walls)
        note = "CDR bytes made beforehand" if name == "mcap" else "CDR encoding included"
        print(f"  write {name:10s} {rates[name]:>10,.0f} msg/s   ({n:,} messages, {note})")
    print(f"  write skillbank / mcap = {rates['skillbank'] / rates['mcap']:.1f}x")


if __name__ == "__main__":
    main()
