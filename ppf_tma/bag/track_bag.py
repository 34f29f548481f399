"""The output bag of ``bag track``: the estimates of an offline run
(:class:`~ppf_tma.bag.offline.OfflineRun`) as the ``tracker`` node publishes them,
``/track/estimate``, ``/track/odom``, ``/track/markers`` and, once a datum is known,
``/track/fix``, with the node's conversions (:mod:`ppf_tma.interface.messages`,
:mod:`ppf_tma.interface.markers`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ppf_tma.bag.build import build_message
from ppf_tma.bag.offline import (
    ESTIMATE_TOPIC,
    MARKERS_TOPIC,
    TRACK_FIX_TOPIC,
    TRACK_ODOM_TOPIC,
    OfflineRun,
)
from ppf_tma.bag.writer import BagWriter, qos_profile
from ppf_tma.interface import conversions as conv
from ppf_tma.interface import messages, topics
from ppf_tma.interface.markers import TacticalPicture, output_ellipses


def write_track_bag(result: OfflineRun, out: Path, storage: str, source: Path) -> int:
    """Write the estimates as ``/track/estimate``, ``/track/odom``, ``/track/markers`` (the
    node's messages: a ``DELETEALL`` at the first estimate's time, as the node sends at its
    start; the markers' ``DELETE`` of the contacts that went away) and, once a datum is known,
    ``/track/fix``.

    :param result: the run.
    :param out: bag directory to create.
    :param storage: ``mcap`` or ``sqlite3``.
    :param source: the input bag (named in ``custom_data``).
    :returns: the messages written.
    """
    frame = result.world_frame
    custom = {
        "ppf_tma.generator": "ppf-tma bag track",
        "ppf_tma.source": str(source),
        "ppf_tma.tracker_config": repr(result.config),
    }
    qos = [qos_profile(depth=result.options.publish_queue_depth)]
    estimate_type, odometry_type = topics.TRACK_ESTIMATE_TYPE, topics.ODOMETRY_TYPE
    picture = TacticalPicture(frame, result.options.marker_style())
    ellipses = output_ellipses([scan.output for scan in result.scans])
    gone = list(reversed(result.gone))
    written = 0
    with BagWriter(out, storage, custom, discard_on_error=True) as writer:
        writer.add_topic(ESTIMATE_TOPIC, estimate_type, qos)
        writer.add_topic(TRACK_ODOM_TOPIC, odometry_type, qos)
        writer.add_topic(MARKERS_TOPIC, topics.MARKER_ARRAY_TYPE, qos)
        if any(scan.geo is not None for scan in result.scans):
            writer.add_topic(TRACK_FIX_TOPIC, topics.NAVSAT_FIX_TYPE, qos)

        def markers(time_s: float, fields: dict[str, Any]) -> int:
            if not fields["markers"]:
                return 0
            message = build_message(topics.MARKER_ARRAY_TYPE, fields)
            writer.write_message(MARKERS_TOPIC, _ns(time_s), message)
            return 1

        if result.scans:  # as the node starts: a display replaying this bag live (or
            # looping it) drops the markers an earlier run or loop left
            start_s = result.scans[0].output.time_s
            written += markers(start_s, picture.cleared(start_s))
        for k, scan in enumerate(result.scans):
            while gone and gone[-1].index <= k:
                event = gone.pop()
                written += markers(event.time_s, picture.deleted(event.contact_ids, event.time_s))
            o = scan.output
            ns = _ns(o.time_s)
            fields = messages.track_estimate_fields(o, frame, scan.geo)
            writer.write_message(ESTIMATE_TOPIC, ns, build_message(estimate_type, fields))
            if scan.geo is not None and o.valid:
                fields = messages.track_fix_fields(o, scan.geo)
                message = build_message(topics.NAVSAT_FIX_TYPE, fields)
                writer.write_message(TRACK_FIX_TOPIC, ns, message)
                written += 1
            fields = messages.track_odometry_fields(o, frame)
            writer.write_message(TRACK_ODOM_TOPIC, ns, build_message(odometry_type, fields))
            picture.record(o)
            written += 2 + markers(o.time_s, picture.markers(o, ellipses[k]))
        for event in reversed(gone):
            written += markers(event.time_s, picture.deleted(event.contact_ids, event.time_s))
    return written


def _ns(time_s: float) -> int:
    """Nanoseconds of a stamp (as its header has it)."""
    stamp = conv.stamp_fields(time_s)
    return int(stamp["sec"]) * 1_000_000_000 + int(stamp["nanosec"])
