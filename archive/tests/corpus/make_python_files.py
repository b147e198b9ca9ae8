"""Writes the two foreign MCAP files of the damaged-file corpus with the reference Python
writer (`pip install mcap`). Run from this directory: python3 make_python_files.py

foreign_python.mcap: a valid, uncompressed MCAP file from another tool (no pipeline format
                     marker): the readers must call it foreign.
zstd_python.mcap:    the same content with zstd-compressed chunks, which the pure-Rust reader
                     cannot read: the readers must say so, naming the Chunk record.

The writer's library string and times are fixed so that the files are reproducible.
"""
import json
from mcap.writer import Writer, CompressionType


def write(path, compression):
    with open(path, "wb") as f:
        w = Writer(f, compression=compression)
        w.start(profile="", library="python-corpus-writer")
        schema = w.register_schema(
            name="Pose", encoding="jsonschema",
            data=json.dumps({"type": "object", "properties": {"x": {"type": "number"}}}).encode())
        ch = w.register_channel(topic="/pose", message_encoding="json", schema_id=schema)
        for i in range(20):
            w.add_message(channel_id=ch, log_time=1000 + i, publish_time=1000 + i, sequence=i,
                          data=json.dumps({"x": i * 0.5}).encode())
        w.add_attachment(create_time=5, log_time=5, name="notes.txt", media_type="text/plain",
                         data=b"recorded elsewhere\n")
        w.add_metadata(name="robot", data={"name": "other"})
        w.finish()


write("foreign_python.mcap", CompressionType.NONE)
write("zstd_python.mcap", CompressionType.ZSTD)
