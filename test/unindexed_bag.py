"""A bag's .mcap written again by the mcap library with only some index types (MCAP makes them optional)."""

from __future__ import annotations

import io

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def rewrite_indexed(path, index_types) -> None:
    """Rewrite a bag's .mcap with the mcap library, writing only ``index_types`` (small chunks)."""
    source = next(path.glob("*.mcap"))
    reader = make_reader(io.BytesIO(source.read_bytes()))
    out = io.BytesIO()
    writer = Writer(out, chunk_size=2048, index_types=index_types, compression=CompressionType.NONE)
    writer.start(profile="ros2", library="test")
    schemas, channels = {}, {}
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        if schema.id not in schemas:
            schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
        if channel.id not in channels:
            channels[channel.id] = writer.register_channel(
                channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata
            )
        writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
    writer.finish()
    source.write_bytes(out.getvalue())
