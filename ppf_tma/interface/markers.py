"""``track/markers``: the tracker's tactical picture as ``visualization_msgs/MarkerArray`` fields.

ROS-free, like :mod:`ppf_tma.interface.messages`: the node fills an rclpy message from these
dicts (:func:`ppf_tma.ros.msgfill.build`) and ``bag track`` a rosbags one, so both hold the
same markers.  Per contact, one marker in each namespace of :data:`NAMESPACES`, all with the
contact's id :func:`marker_id` (stable: the same contact has the same ids in every process):

* ``position``: a sphere at the estimated position (``marker_scale_m`` across);
* ``ellipse``: the 2-sigma position ellipse, a closed line strip through
  ``mean + 2 V diag(sqrt(lambda)) (cos t, sin t)`` where ``V diag(lambda) V^T`` is the
  eigen-decomposition of the position covariance (semi-axes ``2 sqrt(lambda)``; a 2-D
  Gaussian puts 86.5 % of its mass inside), coloured by the solution's quality
  (:data:`QUALITY_COLORS`: red unobservable, amber converging, green solid);
* ``velocity``: an arrow from the position to where the estimated velocity takes the contact
  in ``marker_velocity_horizon_s`` (a TMA plot's speed leader);
* ``bearing``: the last bearing's line from the ownship (the true bearing the filter used),
  ``marker_bearing_length_m`` long, or to the estimate's range when that is 0;
* ``trail``: a line strip through the last ``marker_trail_length`` estimates;
* ``label``: text above the position: id, filter, range, course, speed, and the quality
  with the range sigma (and ``L/R ambiguous`` while a towed array's contact is unresolved).

A towed array's contact whose left/right ambiguity is open (``TrackOutput.mirror_state``)
also gets its mirror, marked as ambiguous, in the namespaces of :data:`MIRROR_NAMESPACES`:
``mirror_position``, a translucent grey sphere at the mirror's position; ``mirror_ellipse``,
its 2-sigma ellipse **dashed** (a line list of every other segment), in the quality's colour;
``mirror_label``, ``ID mirror?``.  The estimate that resolves the ambiguity deletes them.

Everything is in the tracker's ``world_frame`` (ENU, REP 103), stamped with the estimate's
stamp, ``z = 0``.  A contact that goes away (``contact_timeout``, eviction, ``~/reset``, a
time jump) gets one ``DELETE`` per namespace (:meth:`TacticalPicture.deleted`); a marker kind
switched off by its parameter (0) is sent as ``DELETE`` too, so it disappears at once.  The
only nautical angle drawn, the bearing line, crosses into ENU through
:func:`ppf_tma.interface.conversions.enu_directions_from_bearings`.
"""

from __future__ import annotations

import colorsys
import math
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.models import KNOT_MPS
from ppf_tma.core.quality import (
    QUALITY_CONVERGING,
    QUALITY_NAMES,
    QUALITY_SOLID,
    QUALITY_UNOBSERVABLE,
)
from ppf_tma.core.tracking import TrackOutput
from ppf_tma.interface.conversions import (
    Fields,
    enu_directions_from_bearings,
    header_fields,
)
from ppf_tma.interface.shards import contact_hash

ARROW, SPHERE, LINE_STRIP, LINE_LIST, TEXT_VIEW_FACING = 0, 2, 4, 5, 9
"""``visualization_msgs/Marker`` types used here."""
ADD, DELETE, DELETEALL = 0, 2, 3
"""``visualization_msgs/Marker`` actions."""
NAMESPACES = ("position", "ellipse", "velocity", "bearing", "trail", "label")
"""Marker namespaces, one marker per contact in each."""
MIRROR_NAMESPACES = ("mirror_position", "mirror_ellipse", "mirror_label")
"""Namespaces of an unresolved towed-array contact's mirror (one marker each)."""
_GREY = (0.6, 0.6, 0.6)
ELLIPSE_SIGMAS = 2.0
"""The position ellipse is this many standard deviations."""
ELLIPSE_SEGMENTS = 48
"""Segments of the ellipse's line strip (it has one more point: closed)."""
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_WHITE = (1.0, 1.0, 1.0)
QUALITY_COLORS: dict[int, tuple[float, float, float]] = {
    QUALITY_UNOBSERVABLE: (0.90, 0.15, 0.15),
    QUALITY_CONVERGING: (1.00, 0.70, 0.00),
    QUALITY_SOLID: (0.15, 0.80, 0.25),
}
"""The ellipse's colour per quality state (red, amber, green: the operator's traffic light)."""


@dataclass(frozen=True)
class MarkerStyle:
    """What the markers show (the node options ``marker_*``).

    :param velocity_horizon_s: the velocity arrow's time span, s (0: no arrow).
    :param bearing_length_m: the bearing line's length, m (0: to the estimate's range).
    :param trail_length: estimates in a contact's trail (0: no trail).
    :param scale_m: the position sphere's diameter, m; line widths and text follow it.
    """

    velocity_horizon_s: float = 600.0
    bearing_length_m: float = 0.0
    trail_length: int = 100
    scale_m: float = 200.0


def marker_id(contact_id: str) -> int:
    """The markers' id of a contact: 31 bits of its SHA-256 (the shards' stable hash), the
    same in every process, so trackers on shards of one topic do not overwrite each other.

    :param contact_id: the contact.
    """
    return contact_hash(contact_id) & 0x7FFF_FFFF


def contact_color(contact_id: str) -> tuple[float, float, float]:
    """A stable, saturated colour of a contact (hue from its hash).

    :param contact_id: the contact.
    """
    hue = (contact_hash(contact_id) >> 11) / float(1 << 53)
    r, g, b = colorsys.hsv_to_rgb(hue, 0.85, 1.0)
    return r, g, b


def ellipse_points(
    means: FloatArray,
    covariances: FloatArray,
    sigmas: float = ELLIPSE_SIGMAS,
    segments: int = ELLIPSE_SEGMENTS,
) -> FloatArray:
    """Closed outlines of the *sigmas*-sigma ellipses of 2-D Gaussians, batched.

    :param means: centres ``(S, 2)``.
    :param covariances: ``(S, 2, 2)`` (symmetrised; negative eigenvalues clipped to 0).
    :param sigmas: standard deviations of the outline.
    :param segments: segments of each outline.
    :returns: ``(S, segments + 1, 2)``; the last point is the first.
    """
    cov = np.asarray(covariances, dtype=np.float64)
    eigenvalues, eigenvectors = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    semi_axes = sigmas * np.sqrt(np.clip(eigenvalues, 0.0, None))  # (S, 2)
    axes = eigenvectors * semi_axes[:, None, :]  # column j: eigenvector j times its semi-axis
    t = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    t[-1] = 0.0  # closed exactly
    circle = np.stack((np.cos(t), np.sin(t)), axis=-1)  # (K, 2)
    points = np.einsum("kj,sij->ski", circle, axes)
    return np.asarray(np.asarray(means, dtype=np.float64)[:, None, :] + points)


def position_covariances(outputs: Sequence[TrackOutput]) -> FloatArray:
    """The ``(S, 2, 2)`` position blocks (x, y) of the outputs' ``[x, vx, y, vy]`` covariances.

    :param outputs: tracker outputs.
    """
    cov = np.asarray([o.covariance for o in outputs], dtype=np.float64).reshape(-1, 4, 4)
    return np.asarray(cov[:, [0, 2]][:, :, [0, 2]])


def output_ellipses(outputs: Sequence[TrackOutput]) -> FloatArray:
    """The 2-sigma position ellipses of many outputs at once, ``(S, K, 2)``.

    :param outputs: tracker outputs.
    """
    if not outputs:
        return np.zeros((0, ELLIPSE_SEGMENTS + 1, 2))
    means = np.asarray([(o.state[0], o.state[2]) for o in outputs], dtype=np.float64)
    return ellipse_points(means, position_covariances(outputs))


def _point(x: float, y: float) -> Fields:
    return {"x": float(x), "y": float(y), "z": 0.0}


def _points(xy: FloatArray | Iterable[tuple[float, float]]) -> list[Fields]:
    return [{"x": x, "y": y, "z": 0.0} for x, y in np.asarray(xy, dtype=np.float64).tolist()]


def _color(rgb: tuple[float, float, float], alpha: float) -> Fields:
    return {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": alpha}


def _mix(
    rgb: tuple[float, float, float], other: tuple[float, float, float], w: float
) -> tuple[float, float, float]:
    return (
        (1 - w) * rgb[0] + w * other[0],
        (1 - w) * rgb[1] + w * other[1],
        (1 - w) * rgb[2] + w * other[2],
    )


def _deleted(header: Fields, ns: str, mid: int) -> Fields:
    return {
        "header": header,
        "ns": ns,
        "id": mid,
        "action": DELETE,
        "pose": {"orientation": _IDENTITY},
    }


def label_text(output: TrackOutput) -> str:
    """The label of a contact: id and filter, then range, course and speed.

    :param output: the tracker's output.
    """
    course_deg = math.degrees(output.course_rad) % 360.0
    speed = output.speed_mps
    return (
        f"{output.contact_id} ({output.filter}, {output.scans} "
        f"scan{'' if output.scans == 1 else 's'})\n"
        f"R {output.range_m / 1000.0:.2f} km  C {course_deg:03.0f}\u00b0  "
        f"S {speed:.1f} m/s ({speed / KNOT_MPS:.1f} kn)\n"
        f"{QUALITY_NAMES[output.quality]}  \u03c3R {output.range_sigma_m / 1000.0:.2f} km"
        + ("" if output.ambiguity_resolved else "\nL/R ambiguous: mirror dashed")
    )


class TacticalPicture:
    """The markers of every contact, and the trails they need (see the module doc).

    Call :meth:`record` with every estimate (cheap: it appends to the contact's bounded
    trail), :meth:`markers` only when someone listens, and :meth:`deleted` with the contacts
    that went away.

    :param world_frame: the frame of every marker.
    :param style: what the markers show.
    """

    def __init__(self, world_frame: str, style: MarkerStyle = MarkerStyle()) -> None:
        self.world_frame = world_frame
        self.style = style
        self._trails: dict[str, deque[tuple[float, float]]] = {}
        self._mirrored: set[str] = set()  # contacts whose mirror markers are drawn

    def restyle(self, world_frame: str, style: MarkerStyle) -> None:
        """Use a new frame and style (trails are cut to the new length).

        :param world_frame: the frame of every marker.
        :param style: what the markers show.
        """
        self.world_frame = world_frame
        if style.trail_length != self.style.trail_length:
            self._trails = {
                cid: deque(trail, maxlen=style.trail_length) for cid, trail in self._trails.items()
            }
        self.style = style

    @property
    def contacts(self) -> tuple[str, ...]:
        """The contacts with a trail."""
        return tuple(self._trails)

    def trail(self, contact_id: str) -> list[tuple[float, float]]:
        """A contact's trail, oldest first (``(x, y)`` of its recent estimates).

        :param contact_id: the contact.
        """
        return list(self._trails.get(contact_id, ()))

    def record(self, output: TrackOutput) -> None:
        """Add an estimate to its contact's trail (a non-finite one is skipped).

        :param output: the tracker's output.
        """
        if not output.valid or self.style.trail_length <= 0:
            return
        trail = self._trails.get(output.contact_id)
        if trail is None:
            trail = self._trails[output.contact_id] = deque(maxlen=self.style.trail_length)
        trail.append((float(output.state[0]), float(output.state[2])))

    def markers(self, output: TrackOutput, ellipse: FloatArray | None = None) -> Fields:
        """``MarkerArray`` fields of one contact after an estimate (no marker when the estimate
        is not finite: the previous ones stay).

        :param output: the tracker's output (already :meth:`record`-ed).
        :param ellipse: its ellipse outline ``(K, 2)`` when computed in a batch
            (:func:`output_ellipses`); computed here when None.
        """
        if not output.valid:
            return {"markers": []}
        style = self.style
        cid = output.contact_id
        mid = marker_id(cid)
        header = header_fields(output.time_s, self.world_frame)
        rgb = contact_color(cid)
        width = style.scale_m / 5.0
        x, vx, y, vy = (float(v) for v in output.state)
        if ellipse is None:
            ellipse = output_ellipses([output])[0]

        def marker(ns: str, kind: int, alpha: float, scale: tuple[float, float, float]) -> Fields:
            return {
                "header": header,
                "ns": ns,
                "id": mid,
                "type": kind,
                "action": ADD,
                "pose": {"position": _point(0.0, 0.0), "orientation": _IDENTITY},
                "scale": {"x": scale[0], "y": scale[1], "z": scale[2]},
                "color": _color(rgb, alpha),
            }

        position = marker("position", SPHERE, 1.0, (style.scale_m,) * 3)
        position["pose"] = {"position": _point(x, y), "orientation": _IDENTITY}
        outline = marker("ellipse", LINE_STRIP, 0.9, (width, 0.0, 0.0))
        outline["color"] = _color(QUALITY_COLORS[output.quality], 0.9)
        outline["points"] = _points(ellipse)
        out = [position, outline]
        if style.velocity_horizon_s > 0.0:
            arrow = marker("velocity", ARROW, 1.0, (width, 3.0 * width, 4.0 * width))
            h = style.velocity_horizon_s
            arrow["points"] = [_point(x, y), _point(x + h * vx, y + h * vy)]
            out.append(arrow)
        else:
            out.append(_deleted(header, "velocity", mid))
        out.append(self._bearing_line(output, marker("bearing", LINE_STRIP, 0.7, (width, 0, 0))))
        trail = self._trails.get(cid)
        if trail is not None and len(trail) >= 2:
            line = marker("trail", LINE_STRIP, 0.5, (0.5 * width, 0.0, 0.0))
            line["points"] = _points(trail)
            out.append(line)
        else:
            out.append(_deleted(header, "trail", mid))
        label = marker("label", TEXT_VIEW_FACING, 1.0, (0.0, 0.0, 1.5 * style.scale_m))
        label["pose"] = {"position": _point(x, y + 2.0 * style.scale_m), "orientation": _IDENTITY}
        label["color"] = _color(_mix(rgb, _WHITE, 0.6), 1.0)
        label["text"] = label_text(output)
        out.append(label)
        out += self._mirror(output, marker, header, mid)
        return {"markers": out}

    def _mirror(
        self,
        output: TrackOutput,
        marker: Callable[[str, int, float, tuple[float, float, float]], Fields],
        header: Fields,
        mid: int,
    ) -> list[Fields]:
        """The mirror's markers of an unresolved towed-array contact; their ``DELETE``s once
        it is resolved (only for a contact that had them: other contacts get none)."""
        cid = output.contact_id
        if output.mirror_state is None or output.mirror_covariance is None:
            if cid not in self._mirrored:
                return []
            self._mirrored.discard(cid)
            return [_deleted(header, ns, mid) for ns in MIRROR_NAMESPACES]
        self._mirrored.add(cid)
        style = self.style
        x, y = float(output.mirror_state[0]), float(output.mirror_state[2])
        cov = np.asarray(output.mirror_covariance, dtype=np.float64).reshape(4, 4)
        outline = ellipse_points(np.array([[x, y]]), cov[[0, 2]][:, [0, 2]][None])[0]
        sphere = marker("mirror_position", SPHERE, 0.35, (style.scale_m,) * 3)
        sphere["pose"] = {"position": _point(x, y), "orientation": _IDENTITY}
        sphere["color"] = _color(_GREY, 0.35)
        dashed = marker("mirror_ellipse", LINE_LIST, 0.6, (style.scale_m / 5.0, 0.0, 0.0))
        dashed["color"] = _color(QUALITY_COLORS[output.quality], 0.6)
        dashed["points"] = _points(_dashes(outline))
        text = marker("mirror_label", TEXT_VIEW_FACING, 0.8, (0.0, 0.0, 1.5 * style.scale_m))
        text["pose"] = {"position": _point(x, y + 2.0 * style.scale_m), "orientation": _IDENTITY}
        text["color"] = _color(_GREY, 0.8)
        text["text"] = f"{cid} mirror? (L/R ambiguous)"
        return [sphere, dashed, text]

    def _bearing_line(self, output: TrackOutput, line: Fields) -> Fields:
        """The last bearing from the ownship (the true bearing used; the estimate's own
        bearing when the output does not carry it)."""
        bearing = output.measured_bearing_rad
        if not math.isfinite(bearing):
            bearing = output.bearing_rad
        length = self.style.bearing_length_m or output.range_m
        east, north = enu_directions_from_bearings(bearing).tolist()
        ox, oy = float(output.ownship[0]), float(output.ownship[2])
        line["points"] = [_point(ox, oy), _point(ox + length * east, oy + length * north)]
        line["color"] = _color(_mix(contact_color(output.contact_id), _WHITE, 0.5), 0.7)
        return line

    def cleared(self, time_s: float) -> Fields:
        """``MarkerArray`` fields of one ``DELETEALL`` marker (every marker on the topic goes,
        also those an earlier run left; the trails are kept: the next estimate of a contact
        draws its markers again).

        :param time_s: the stamp, s (>= 0).
        """
        header = header_fields(max(time_s, 0.0), self.world_frame)
        self._mirrored.clear()
        return {"markers": [{**_deleted(header, "", 0), "action": DELETEALL}]}

    def deleted(self, contact_ids: Iterable[str], time_s: float) -> Fields:
        """``MarkerArray`` fields deleting every marker of contacts that went away; their
        trails are forgotten.

        :param contact_ids: the contacts.
        :param time_s: the stamp, s (>= 0).
        """
        header = header_fields(max(time_s, 0.0), self.world_frame)
        out = []
        for cid in contact_ids:
            self._trails.pop(cid, None)
            mid = marker_id(cid)
            out += [_deleted(header, ns, mid) for ns in NAMESPACES]
            if cid in self._mirrored:
                self._mirrored.discard(cid)
                out += [_deleted(header, ns, mid) for ns in MIRROR_NAMESPACES]
        return {"markers": out}


def _dashes(outline: FloatArray) -> FloatArray:
    """A closed outline ``(K + 1, 2)`` as a dashed line list: the point pairs of every other
    segment ``(K, 2)`` (``K`` even)."""
    starts = outline[0:-1:2]
    ends = outline[1::2]
    count = min(len(starts), len(ends))
    pairs = np.empty((2 * count, 2))
    pairs[0::2], pairs[1::2] = starts[:count], ends[:count]
    return pairs
