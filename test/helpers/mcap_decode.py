"""A bag's messages decoded with the schemas its mcap file embeds (as Foxglove reads it), with
the ``mcap`` and ``mcap-ros2-support`` packages, not rosbags."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def decoded(bag: Path) -> dict[str, list[tuple[int, Any]]]:
    """topic -> [(log time ns, decoded message)] of an mcap bag, with the embedded schemas.

    :param bag: the bag directory (one ``.mcap`` file).
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    [path] = bag.glob("*.mcap")
    out: dict[str, list[tuple[int, Any]]] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, msg))
    return out
