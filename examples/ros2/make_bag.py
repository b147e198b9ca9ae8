"""Writes a small ROS 2 bag of a demonstration, as a robot's recorder would, with the
reference writer (`pip install mcap mcap-ros2-support`):

    python3 make_bag.py [--compression zstd|lz4|none] [--from DEMONSTRATIONS.mcap] [OUT_DIR]

The demonstration is the simulated demonstrator's (the pipeline's `record_demonstrations`,
committed as results/demonstrations/demonstrations.mcap): for each step the world state and
the action performed, as `std_msgs/msg/String` on /demo/state and /demo/action, and what the
robot perceived as a custom `lab_msgs/msg/Effects` message on /demo/effects (the four
continuous perceptions, and the shape and size of the object acted on). OUT_DIR (default
`bag`) is a rosbag2 directory: `metadata.yaml` and `bag_0.mcap`, zstd-compressed chunks by
default as rosbag2's MCAP writer does. Step i is logged at START + i seconds; the file's bytes
depend only on the demonstration and the writer's version.
"""
import argparse
import json
import os

from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_FROM = os.path.join(HERE, "..", "..", "results", "demonstrations", "demonstrations.mcap")
SECOND = 1_000_000_000
START = 1_700_000_000 * SECOND
EFFECTS = "\n".join([
    "# What the robot perceived while the demonstrator acted.",
    "float64 obj_vel",
    "float64 obj_hand_vel",
    "float64 hand_vel",
    "float64 contact",
    "string shape",
    "string size",
])
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE}


def steps(path):
    """(state, action, effects) per step of a pipeline demonstrations file, in step order."""
    by_topic = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
            by_topic.setdefault(channel.topic, []).append(json.loads(message.data))
    effects = {e["index"]: e for e in by_topic.get("/demo/effects", [])}
    actions = {a["index"]: a["action"] for a in by_topic["/demo/true_action"]}
    return [(s["state"], actions[s["index"]], effects.get(s["index"]))
            for s in by_topic["/demo/state"]]


def number(x):
    return float(x) if not isinstance(x, str) else float(x.replace("Infinity", "inf"))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", nargs="?", default="bag")
    p.add_argument("--compression", choices=sorted(COMPRESSION), default="zstd")
    p.add_argument("--from", dest="source", default=DEFAULT_FROM)
    a = p.parse_args()
    demo = steps(a.source)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "bag_0.mcap"), "wb") as f:
        w = Writer(f, compression=COMPRESSION[a.compression])
        string = w.register_msgdef("std_msgs/msg/String", "string data")
        effects = w.register_msgdef("lab_msgs/msg/Effects", EFFECTS)
        for i, (state, action, e) in enumerate(demo):
            t = START + i * SECOND
            w.write_message("/demo/state", string, {"data": state}, log_time=t, publish_time=t,
                            sequence=i)
            w.write_message("/demo/action", string, {"data": action}, log_time=t,
                            publish_time=t, sequence=i)
            c = e["continuous"] if e else {}
            o = e["object"] if e else {}
            w.write_message("/demo/effects", effects, {
                "obj_vel": number(c.get("ObjVel", 0.0)),
                "obj_hand_vel": number(c.get("ObjHandVel", 0.0)),
                "hand_vel": number(c.get("HandVel", 0.0)),
                "contact": number(c.get("Contact", 0.0)),
                "shape": o.get("Shape", ""), "size": o.get("Size", ""),
            }, log_time=t, publish_time=t, sequence=i)
        w.finish()
    n = len(demo)
    topics = [("/demo/state", "std_msgs/msg/String"), ("/demo/action", "std_msgs/msg/String"),
              ("/demo/effects", "lab_msgs/msg/Effects")]
    lines = [
        "rosbag2_bagfile_information:",
        "  version: 5",
        "  storage_identifier: mcap",
        "  duration:",
        f"    nanoseconds: {max(n - 1, 0) * SECOND}",
        "  starting_time:",
        f"    nanoseconds_since_epoch: {START}",
        f"  message_count: {3 * n}",
        "  topics_with_message_count:",
    ]
    for name, ty in topics:
        lines += [
            "    - topic_metadata:",
            f"        name: {name}",
            f"        type: {ty}",
            "        serialization_format: cdr",
            '        offered_qos_profiles: ""',
            f"      message_count: {n}",
        ]
    lines += [
        '  compression_format: ""',
        '  compression_mode: ""',
        "  relative_file_paths:",
        "    - bag_0.mcap",
    ]
    with open(os.path.join(a.out, "metadata.yaml"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print(f"wrote {a.out}/metadata.yaml and {a.out}/bag_0.mcap: {n} steps, {a.compression}")


if __name__ == "__main__":
    main()
