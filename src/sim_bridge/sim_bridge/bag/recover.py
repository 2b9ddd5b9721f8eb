"""Rewrite a damaged bag (e.g. recorder killed with SIGKILL) as a valid, complete bag.

Command line: ``python -m sim_bridge.bag.info SOURCE --recover DESTINATION``.
"""
from sim_bridge.bag.reader import open_bag
from sim_bridge.bag.writer import BagWriter


def recover_bag(source, destination, compression='zstd', overwrite=False):
    """Copy every readable message of ``source`` into a new bag directory ``destination``.

    Keeps the stored schemas, QoS profiles, type hashes and timestamps; returns the new
    bag's metadata mapping. The source is never modified.
    """
    reader = open_bag(source, allow_truncated=True)
    schemas = {}
    for f in reader.files:
        for channel in f.channels.values():
            schemas.setdefault(channel.topic, f.schemas[channel.schema_id].data.decode('utf-8'))
    with BagWriter(destination, compression=compression, overwrite=overwrite) as writer:
        for info in reader.topics.values():
            writer.add_topic(info.name, info.type, info.qos, info.type_hash,
                             schema_text=schemas[info.name])
        for message in reader.messages():
            writer.write(message.topic, message.data, message.log_time_ns,
                         message.publish_time_ns)
    return writer.metadata()

