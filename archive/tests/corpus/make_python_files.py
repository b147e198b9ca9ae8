"""Writes the corpus files that come from the reference Python writers (`pip install mcap
mcap-ros2-support`). Run from this directory, or name the directory to write into:

    python3 make_python_files.py [DIR]

The archive tests run this script into a temporary directory (`python_writers` in the
interop tests) and check the fresh files the way they check the committed copies, so a new
writer version that changes what the reader must accept is noticed.

foreign_python.mcap:   a valid, uncompressed MCAP file from another tool (no pipeline format
                       marker) with an attachment and a metadata record: the pipeline's
                       readers must call it foreign.
zstd_python.mcap:      the same content with zstd-compressed chunks (the Python writer's default).
bare_python.mcap:      no attachments, no metadata, and a channel without messages, uncompressed:
                       the writer then emits empty AttachmentIndex and MetadataIndex groups in
                       its summary offsets, which the scanner once called corrupt.
bare_zstd_python.mcap: the same, zstd-compressed.
bare_lz4_python.mcap:  the same, lz4-compressed.
ros2_python.mcap:      a ROS 2 file (profile ros2, CDR messages, ros2msg schemas) from the
                       mcap-ros2-support writer, zstd-compressed: std_msgs/msg/String state
                       and action topics, geometry_msgs/msg/TwistStamped effects with the
                       dependency definitions in the schema text as rosbag2 stores them, and
                       pipeline_msgs/msg/Probe, a message with one field of every CDR shape
                       the decoder reads (its values are in PROBES below, for the tests).

The writer's library string and the times are fixed so that the files are reproducible for
one version of the writers.
"""
import json
import os
import sys

from mcap.writer import CompressionType, Writer

OUT = sys.argv[1] if len(sys.argv) > 1 else "."

POSE_SCHEMA = json.dumps({"type": "object", "properties": {"x": {"type": "number"}}}).encode()


def write_pose(name, compression, extras):
    with open(os.path.join(OUT, name), "wb") as f:
        w = Writer(f, compression=compression)
        w.start(profile="", library="python-corpus-writer")
        schema = w.register_schema(name="Pose", encoding="jsonschema", data=POSE_SCHEMA)
        ch = w.register_channel(topic="/pose", message_encoding="json", schema_id=schema)
        if not extras:
            w.register_channel(topic="/silent", message_encoding="json", schema_id=schema)
        for i in range(20):
            w.add_message(channel_id=ch, log_time=1000 + i, publish_time=1000 + i, sequence=i,
                          data=json.dumps({"x": i * 0.5}).encode())
        if extras:
            w.add_attachment(create_time=5, log_time=5, name="notes.txt",
                             media_type="text/plain", data=b"recorded elsewhere\n")
            w.add_metadata(name="robot", data={"name": "other"})
        w.finish()


write_pose("foreign_python.mcap", CompressionType.NONE, extras=True)
write_pose("zstd_python.mcap", CompressionType.ZSTD, extras=True)
write_pose("bare_python.mcap", CompressionType.NONE, extras=False)
write_pose("bare_zstd_python.mcap", CompressionType.ZSTD, extras=False)
write_pose("bare_lz4_python.mcap", CompressionType.LZ4, extras=False)

# ---------------------------------------------------------------------------- ROS 2

from mcap_ros2.writer import Writer as Ros2Writer  # noqa: E402

SEP = "=" * 80
TWIST_STAMPED = "\n".join([
    "# A twist with reference coordinate frame and timestamp",
    "std_msgs/Header header",
    "Twist twist",
    SEP,
    "MSG: std_msgs/Header",
    "builtin_interfaces/Time stamp",
    "string frame_id",
    SEP,
    "MSG: builtin_interfaces/Time",
    "int32 sec",
    "uint32 nanosec",
    SEP,
    "MSG: geometry_msgs/Twist",
    "Vector3  linear",
    "Vector3  angular",
    SEP,
    "MSG: geometry_msgs/Vector3",
    "float64 x",
    "float64 y",
    "float64 z",
])
PROBE = "\n".join([
    "# One field of every shape the CDR decoder reads.",
    "int32 LIMIT=7  # a constant: not serialized",
    "bool flag",
    "byte raw",
    "char letter",
    "int8 i8",
    "uint8 u8 1  # a default value",
    "int16 i16",
    "uint16 u16",
    "int32 i32",
    "uint32 u32",
    "int64 i64",
    "uint64 u64",
    "float32 f32",
    "float64 f64",
    "string text",
    "string<=8 short_text",
    "float64[3] fixed",
    "int16[] dynamic",
    "uint8[<=4] bounded",
    "string[] names",
    "Pair inner",
    "Pair[] pairs",
    "builtin_interfaces/Time stamp",
    SEP,
    "MSG: pipeline_msgs/Pair",
    "string key",
    "float64 value",
])
PROBES = [
    {"flag": True, "raw": 200, "letter": 65, "i8": -5, "u8": 250, "i16": -300, "u16": 60000,
     "i32": -70000, "u32": 4000000000, "i64": -5000000000, "u64": 9000000000000000000,
     "f32": 1.5, "f64": -0.1, "text": "héllo", "short_text": "ok", "fixed": [1.0, 2.5, -3.0],
     "dynamic": [1, -2, 3], "bounded": [9, 8], "names": ["a", "", "ccc"],
     "inner": {"key": "k", "value": 2.0},
     "pairs": [{"key": "x", "value": 0.25}, {"key": "yy", "value": -1.0}],
     "stamp": {"sec": 12, "nanosec": 345}},
    {"flag": False, "raw": 0, "letter": 0, "i8": 0, "u8": 0, "i16": 0, "u16": 0, "i32": 0,
     "u32": 0, "i64": 0, "u64": 0, "f32": 0.0, "f64": 0.0, "text": "", "short_text": "",
     "fixed": [0.0, 0.0, 0.0], "dynamic": [], "bounded": [], "names": [],
     "inner": {"key": "", "value": 0.0}, "pairs": [], "stamp": {"sec": 0, "nanosec": 0}},
]

STEPS = [("(Box, ball)", "GrL", 0.0), ("(E, ball)", "TpR", 0.031), ("(E, E)", "TcL", 0.0)]
SECOND = 1_000_000_000
START = 1_700_000_000 * SECOND


def write_ros2(name, compression):
    with open(os.path.join(OUT, name), "wb") as f:
        w = Ros2Writer(f, compression=compression)
        string = w.register_msgdef("std_msgs/msg/String", "string data")
        twist = w.register_msgdef("geometry_msgs/msg/TwistStamped", TWIST_STAMPED)
        probe = w.register_msgdef("pipeline_msgs/msg/Probe", PROBE)
        for i, (state, action, vel) in enumerate(STEPS):
            t = START + i * SECOND
            w.write_message("/state", string, {"data": state}, log_time=t, publish_time=t,
                            sequence=i)
            w.write_message("/action", string, {"data": action}, log_time=t + 1,
                            publish_time=t + 1, sequence=i)
            w.write_message("/effects", twist, {
                "header": {"stamp": {"sec": 1_700_000_000 + i, "nanosec": 2}, "frame_id": "table"},
                "twist": {"linear": {"x": vel, "y": 0.0, "z": -vel}, "angular": {"x": 0.0, "y": 0.0, "z": 1.0}},
            }, log_time=t + 2, publish_time=t + 2, sequence=i)
        for i, p in enumerate(PROBES):
            w.write_message("/probe", probe, p, log_time=START + 10 * SECOND + i, sequence=i)
        w.finish()


write_ros2("ros2_python.mcap", CompressionType.ZSTD)
