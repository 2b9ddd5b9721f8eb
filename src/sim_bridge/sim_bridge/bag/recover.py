"""Rewrite a damaged bag (e.g. recorder killed with SIGKILL) as a valid, complete bag.

Command line: ``python -m sim_bridge.bag.info SOURCE --recover DESTINATION``.

The source is only read, never modified ("nothing recorded is lost"). What is copied:
every message of every complete record up to a truncation (so a bag cut short gives
exactly the messages before the cut, byte for byte), and, past damage that leaves the
file's framing intact, every chunk that still passes its CRC; what was skipped is listed.
"""
from sim_bridge.bag.errors import BagError
from sim_bridge.bag.reader import open_bag
from sim_bridge.bag.writer import BagWriter


def recover_bag(source, destination, compression='zstd', overwrite=False):
    """Copy every readable message of ``source`` into a new bag directory ``destination``.

    Keeps the stored schemas, QoS profiles, type hashes and timestamps; returns the new
    bag's metadata mapping with one more key, ``skipped``: [(file, what)] read around
    (empty for an intact source). The source is never modified.
    """
    reader = open_bag(source, salvage=True)
    skipped = list(reader.damage)
    schemas = {}
    for f in reader.files:
        for channel in f.channels.values():
            schemas.setdefault(channel.topic, f.schemas[channel.schema_id].data.decode(
                'utf-8', errors='replace'))
    with BagWriter(destination, compression=compression, overwrite=overwrite) as writer:
        kept = set()
        for info in reader.topics.values():
            try:
                writer.add_topic(info.name, info.type, info.qos, info.type_hash,
                                 schema_text=schemas[info.name])
                kept.add(info.name)
            except (BagError, ValueError) as exc:   # e.g. a damaged name in an unchunked file
                skipped.append((reader.path, f'topic {info.name!r} and its {info.count} '
                                             f'messages skipped: {exc}'))
        for message in reader.messages():
            if message.topic in kept:
                writer.write(message.topic, message.data, message.log_time_ns,
                             message.publish_time_ns)
    return dict(writer.metadata(), skipped=skipped)
