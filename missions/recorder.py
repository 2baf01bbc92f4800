"""The Rerun recorder of runs: one recording per run, written by a background thread.

Every logging call checks its input, captures the current tick, robot time and wall time, queues
the item and returns. One writer thread turns items into Rerun archetypes and logs them to the
run's own ``RecordingStream`` (never the global one), which writes the ``.rrd`` file. With a
viewer URL, a second stream with the same recording id streams to the live viewer from its own
thread: a gRPC sink with nobody listening buffers and then blocks ``log()``, and that must stall
neither the tick loop nor the file.

Queue policy. ``max_queue`` bounds the items waiting for the writer. The per-tick tree snapshot
(graph and status changes), text at WARN and above (errors, the mission's outcome), flushes and
the end of the recording are essential: they are small and queued even past the bound, so the
file holds one tree row per tick. Everything else (artifacts, robot state, blackboard, INFO text,
scalars) is dropped and counted in :attr:`RerunRecorder.dropped` when
``max_queue`` items are already waiting, so a writer that falls behind sheds artifacts first. The
live viewer is best effort: anything is dropped there when its own queue is full
(:attr:`RerunRecorder.viewer_dropped`); the file is the record.

To keep the writer cheap, blackboard values are logged when their text changes, and robot values
when they change or every :data:`HEARTBEAT` states (plots draw them as steps).

Arrays are queued by reference, not copied (copying a large cloud costs the caller more than the
whole logging budget): do not write into an array after logging it.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import reprlib
import shlex
import threading
import time
import uuid
import weakref
from collections import deque
from collections.abc import Mapping
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import numpy as np
import py_trees
import rerun as rr
import rerun.blueprint as rrb
from py_trees.common import Status

from missions.blueprint import (BLACKBOARD, ROBOT_BODY, ROBOT_HAND, ROBOT_PLOTS,
                                STATUS_COLORS, TREE, TREE_CHANGES, WORLD, default_blueprint,
                                score_colors, tree_layout)
from robot.interface import SPOT, CameraIntrinsics, RobotState

_log = logging.getLogger(__name__)

Record = tuple[str, tuple[Any, ...], bool]
"""What the writer logs: entity path, archetypes, static."""
When = tuple[int, float, float] | None
"""(tick, robot time, wall time) captured when an item was queued; None before the first tick."""
Structure = tuple[tuple[uuid.UUID, str, int], ...]
"""A tree's shape in pre-order: (behaviour id, name, parent index or -1) per node."""

LEVELS = ("TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL")
_LEVEL_ALIASES = {"WARNING": "WARN", "FATAL": "CRITICAL"}
_ESSENTIAL_LEVELS = frozenset({"WARN", "ERROR", "CRITICAL"})
_VIEWER_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")
_STOP = object()
VIEWER_GRACE_S = 2.0
"""How long ``close()`` waits for the live viewer before giving up on what it has not sent."""


class RecorderInputError(ValueError):
    """A logging call got input of the wrong type or shape; the message names the input."""


def recording_hint(path: Path | str) -> str:
    """The command that opens a recording in the Rerun viewer."""
    return f"rerun {shlex.quote(str(path))}"


# --- queue and writer threads -------------------------------------------------------------------

class _Lane:
    """A queue drained by one daemon thread that hands each item to ``handle``; never blocks."""

    def __init__(self, name: str, handle: Callable[[Any], None], max_items: int,
                 on_stop: Callable[[], None]):
        self._handle = handle
        self._on_stop = on_stop
        self._max_items = max_items
        self._items: deque[Any] = deque()
        self._wake = threading.Event()
        self._running = threading.Event()
        self._running.set()
        self._drop_lock = threading.Lock()  # callers on several threads count drops
        self.dropped = 0
        self.errors = 0  # counted by the lane's thread only
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, item: Any, essential: bool = False) -> bool:
        """Queue ``item``; a non-essential one is dropped (and counted) when the queue is full."""
        if not essential and len(self._items) >= self._max_items:
            with self._drop_lock:
                self.dropped += 1
            return False
        self._items.append(item)
        if not self._wake.is_set():
            self._wake.set()
        return True

    @contextmanager
    def paused(self) -> Iterator[None]:
        """Hold the thread before its next item (the queue keeps filling, then drops)."""
        self._running.clear()
        try:
            yield
        finally:
            self._running.set()

    def stop(self, timeout: float) -> bool:
        """Let the thread finish what is queued, run ``on_stop`` and end; False if not within ``timeout``."""
        self.put(_STOP, essential=True)
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _guarded(self, call: Callable[..., None], *args: Any) -> None:
        try:
            call(*args)
        except Exception:  # one bad item must not end the recording
            self.errors += 1
            _log.exception("recorder %s: could not log an item", self._thread.name)

    def _run(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            while self._items:
                self._running.wait()
                item = self._items.popleft()
                if item is _STOP:
                    self._guarded(self._on_stop)
                    return
                self._guarded(self._handle, item)
                time.sleep(0)  # hand the GIL back to the tick loop between items


class _Stream:
    """A RecordingStream fed from one thread, opened on first use: sets the timelines, logs records."""

    def __init__(self, opener: Callable[[], rr.RecordingStream]):
        self._opener = opener
        self._stream: rr.RecordingStream | None = None
        self._when: When = None

    @property
    def stream(self) -> rr.RecordingStream:
        if self._stream is None:
            self._stream = self._opener()
        return self._stream

    def write(self, when: When, records: Sequence[Record]) -> None:
        stream = self.stream
        if when is not None and when != self._when:
            tick, robot_time, wall_time = when
            stream.set_time("tick", sequence=tick)
            stream.set_time("robot_time", duration=robot_time)
            stream.set_time("wall_time", duration=wall_time)
            self._when = when
        for path, archetypes, static in records:
            stream.log(path, *archetypes, static=static)

    def end(self, timeout: float) -> None:
        """Flush what is buffered and close the sinks (this writes the file's footer)."""
        if self._stream is None:
            return
        try:
            self._stream.flush(timeout_sec=timeout)
        except Exception as error:  # a viewer that is gone: give up on what it has not received
            _log.warning("recorder: flush incomplete: %s", error)
        self._stream.disconnect()

    def abandon(self) -> None:
        """Close the sinks without waiting; unblocks a thread stuck logging to a stalled viewer."""
        if self._stream is not None:
            self._stream.disconnect()


class _Pipeline:
    """The writer side: the file stream and its lane, and the optional best-effort viewer stream."""

    def __init__(self, open_file: Callable[[], rr.RecordingStream],
                 open_viewer: Callable[[], rr.RecordingStream] | None, max_queue: int, close_timeout: float):
        self.closed = False
        self._file = _Stream(open_file)
        self._file.stream  # open now: a file that cannot be written is an error of the constructor
        self._viewer = _Stream(open_viewer) if open_viewer is not None else None
        self.viewer_lane = None
        if self._viewer is not None:  # connecting blocks while nobody listens: do it in the lane
            end_viewer = partial(self._viewer.end, VIEWER_GRACE_S)
            self.viewer_lane = _Lane("recorder-viewer", self._write_viewer, max_queue, end_viewer)
        self.file_lane = _Lane("recorder-file", self._write_file, max_queue,
                               partial(self._file.end, close_timeout))
        self._close_timeout = close_timeout

    def submit(self, item: tuple[When, Callable[..., list[Record]], tuple], essential: bool) -> None:
        if not self.closed:
            self.file_lane.put(item, essential)

    def flush(self, timeout: float) -> bool:
        if self.closed:
            return True
        done = threading.Event()
        self.file_lane.put((None, self._barrier, (done, timeout)), essential=True)
        return done.wait(timeout)

    def close(self) -> None:
        self.closed = True
        if not self.file_lane.stop(self._close_timeout):
            _log.warning("recorder: the writer did not finish within %.1f s; the recording may "
                         "miss its last items", self._close_timeout)
        if self.viewer_lane is not None and self._viewer is not None:
            if not self.viewer_lane.stop(VIEWER_GRACE_S):
                _log.warning("recorder: the live viewer is not keeping up; it misses the end of the run")
                threading.Thread(target=self._viewer.abandon, name="recorder-viewer-abandon",
                                 daemon=True).start()

    def _write_file(self, item: tuple[When, Callable[..., list[Record]], tuple]) -> None:
        when, convert, args = item
        records = convert(*args)
        self._file.write(when, records)
        if records and self.viewer_lane is not None:
            self.viewer_lane.put((when, records))

    def _write_viewer(self, item: tuple[When, list[Record]]) -> None:
        assert self._viewer is not None
        self._viewer.write(*item)

    def _barrier(self, done: threading.Event, timeout: float) -> list[Record]:
        self._file.stream.flush(timeout_sec=timeout)
        done.set()
        return []


# --- conversion to archetypes (writer thread) ----------------------------------------------------

class _Summary(reprlib.Repr):
    """Short, bounded text of a blackboard value: arrays by dtype and shape, dataclasses by field."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel, self.maxstring, self.maxother = 3, 120, 120
        self.maxlist = self.maxtuple = self.maxdict = self.maxset = 8

    def repr_ndarray(self, array: np.ndarray, level: int) -> str:
        if array.size <= 6:
            return np.array2string(array, precision=3, separator=", ").replace("\n", "")
        return f"ndarray {array.dtype}{array.shape}"

    def repr_instance(self, obj: Any, level: int) -> str:
        if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
            return super().repr_instance(obj, level)
        name = type(obj).__name__
        if level <= 0:
            return f"{name}(...)"
        fields = dataclasses.fields(obj)
        parts = [f"{f.name}={self.repr1(getattr(obj, f.name), level - 1)}" for f in fields[:8]]
        return f"{name}({', '.join(parts)}{', ...' if len(fields) > 8 else ''})"


_summary = _Summary()
_FLAG_NAMES = ["holding", "e-stopped", "has lease", "arm stowed"]


_STATUS_ORDER = {status: index for index, status in enumerate(STATUS_COLORS)}
_STATUS_RGB = np.array(list(STATUS_COLORS.values()), dtype=np.uint8)
_IMMUTABLE = (str, int, float, bool, type(None))
HEARTBEAT = 10
"""An unchanged robot value is logged again every this many states, so plots reach the present."""


@dataclasses.dataclass(frozen=True)
class _TreeLayout:
    """What stays the same while a tree keeps its shape: ids, labels, positions and edges, converted."""

    nodes: rr.GraphNodes  # node ids, labels, positions; the colours are logged with them each tick
    edges: rr.GraphEdges


class _Converter:
    """Turns queued items into Rerun records; keeps what change detection needs (writer thread)."""

    _MAX_LAYOUTS = 32

    def __init__(self) -> None:
        self._layouts: dict[Structure, _TreeLayout] = {}
        self._last_structure: Structure | None = None
        self._last_layout: _TreeLayout | None = None
        self._statuses: dict[uuid.UUID, Status] = {}
        self._blackboard: dict[str, tuple[object, str]] = {}
        self._blackboard_paths: dict[str, str] = {}
        self._robot: dict[str, tuple[object, int]] = {}
        self._states = 0
        self._conditions: tuple[str, ...] = ()

    def static(self) -> list[Record]:
        half = [SPOT.body_length / 2, SPOT.body_width / 2, 0.1]
        steps = rr.SeriesLines.from_fields(interpolation_mode="StepAfter")  # values are logged on change
        return [
            (WORLD, (rr.ViewCoordinates.RIGHT_HAND_Z_UP,), True),
            (ROBOT_BODY, (rr.TransformAxes3D(0.4), rr.Boxes3D(half_sizes=[half], colors=[(230, 190, 40)])),
             True),
            (ROBOT_HAND, (rr.TransformAxes3D(0.15),), True),
            (f"{ROBOT_PLOTS}/flags", (rr.SeriesLines(names=_FLAG_NAMES, interpolation_mode="StepAfter"),),
             True),
            (f"{ROBOT_PLOTS}/gripper_opening", (steps,), True),
            (f"{ROBOT_PLOTS}/battery", (steps,), True),
        ]

    def tree(self, structure: Structure, statuses: tuple[Status, ...],
             feedbacks: tuple[str, ...]) -> list[Record]:
        if structure is not self._last_structure:
            self._last_layout = self._layouts.get(structure) or self._layout(structure)
            self._last_structure = structure
        layout = self._last_layout
        colors = rr.GraphNodes.from_fields(colors=_STATUS_RGB[[_STATUS_ORDER[status] for status in statuses]])
        records: list[Record] = [(TREE, (layout.nodes, colors, layout.edges), False)]
        previous, current = self._statuses, {}
        lines, failed = [], False
        for (node_id, name, _), status, feedback in zip(structure, statuses, feedbacks):
            current[node_id] = status
            before = previous.get(node_id, Status.INVALID)
            if status is not before:
                reason = f" ({feedback})" if feedback else ""
                lines.append(f"{name}: {before.value} -> {status.value}{reason}")
                failed = failed or status is Status.FAILURE
        self._statuses = current
        if lines:  # one entry per tick, one line per change: one log call however many changed
            changes = rr.TextLog("\n".join(lines), level="WARN" if failed else "INFO")
            records.append((TREE_CHANGES, (changes,), False))
        return records

    def _layout(self, structure: Structure) -> _TreeLayout:
        node_ids = [node_id.hex for node_id, _, _ in structure]
        parents = [parent for _, _, parent in structure]
        edges = [(node_ids[parent], node_ids[index]) for index, parent in enumerate(parents) if parent >= 0]
        nodes = rr.GraphNodes.from_fields(node_ids=node_ids, labels=[name for _, name, _ in structure],
                                          positions=tree_layout(parents))
        layout = _TreeLayout(nodes, rr.GraphEdges(edges, graph_type="directed"))
        if len(self._layouts) >= self._MAX_LAYOUTS:
            self._layouts.clear()
        self._layouts[structure] = layout
        return layout

    def blackboard(self, values: dict[str, object]) -> list[Record]:
        records: list[Record] = []
        for key, value in values.items():
            last = self._blackboard.get(key)
            if last is not None and isinstance(value, _IMMUTABLE) and type(value) is type(last[0]) \
                    and value == last[0]:
                continue
            text = _summary.repr(value)
            if last is None or last[1] != text:
                records.append((self._blackboard_path(key), (rr.TextDocument(text),), False))
            self._blackboard[key] = (value if isinstance(value, _IMMUTABLE) else None, text)
        return records

    def _blackboard_path(self, key: str) -> str:
        path = self._blackboard_paths.get(key)
        if path is None:
            parts = [rr.escape_entity_path_part(part) for part in key.split("/") if part]
            path = self._blackboard_paths[key] = "/".join([BLACKBOARD, *parts])
        return path

    def robot_state(self, state: RobotState) -> list[Record]:
        self._states += 1
        flags = (float(state.holding), float(state.estopped), float(state.has_lease), float(state.arm_stowed))
        candidates = [
            (ROBOT_BODY, state.body_pose, _transform),
            (ROBOT_HAND, state.hand_pose, _transform),
            (f"{ROBOT_PLOTS}/gripper_opening", float(state.gripper_opening), rr.Scalars),
            (f"{ROBOT_PLOTS}/battery", float(state.battery), rr.Scalars),
            (f"{ROBOT_PLOTS}/flags", flags, rr.Scalars),
        ]
        records: list[Record] = [(path, (make(value),), False) for path, value, make in candidates
                                 if self._robot_due(path, value)]
        conditions = (("e-stopped",) if state.estopped else ()) + \
            (() if state.has_lease else ("no lease",)) + tuple(state.faults)
        if conditions != self._conditions:
            text = f"robot: {', '.join(conditions)}" if conditions else "robot: ok"
            records.append((f"{ROBOT_PLOTS}/faults",
                            (rr.TextLog(text, level="WARN" if conditions else "INFO"),), False))
            self._conditions = conditions
        return records

    def _robot_due(self, path: str, value: object) -> bool:
        """Whether a robot value changed, or has not been logged for HEARTBEAT states."""
        last = self._robot.get(path)
        if last is not None and self._states - last[1] < HEARTBEAT and np.array_equal(last[0], value):
            return False
        self._robot[path] = (np.copy(value) if isinstance(value, np.ndarray) else value, self._states)
        return True

    @staticmethod
    def points(path: str, points: np.ndarray, colors: np.ndarray | None,
               radii: float | np.ndarray | None, labels: list[str] | None) -> list[Record]:
        return [(path, (rr.Points3D(points, colors=_rgb(colors), radii=radii, labels=labels),), False)]

    @staticmethod
    def poses(path: str, poses: np.ndarray, scores: np.ndarray | None, length: float,
              labels: list[str] | None) -> list[Record]:
        colors = score_colors(scores) if scores is not None and len(scores) else None
        arrows = rr.Arrows3D(origins=poses[:, :3, 3], vectors=poses[:, :3, 0] * length,
                             colors=colors, labels=labels)
        return [(path, (arrows,), False)]

    @staticmethod
    def arrows(path: str, origins: np.ndarray, vectors: np.ndarray, colors: np.ndarray | None,
               labels: list[str] | None) -> list[Record]:
        arrows = rr.Arrows3D(origins=origins, vectors=vectors, colors=_rgb(colors), labels=labels)
        return [(path, (arrows,), False)]

    @staticmethod
    def boxes3d(path: str, centers: np.ndarray, half_sizes: np.ndarray,
                labels: list[str] | None) -> list[Record]:
        return [(path, (rr.Boxes3D(centers=centers, half_sizes=half_sizes, labels=labels),), False)]

    @staticmethod
    def image(path: str, rgb: np.ndarray) -> list[Record]:
        return [(path, (rr.Image(rgb, color_model="RGB"),), False)]

    @staticmethod
    def depth(path: str, depth: np.ndarray) -> list[Record]:
        return [(path, (rr.DepthImage(depth, meter=1.0),), False)]

    @staticmethod
    def camera(path: str, intrinsics: CameraIntrinsics, pose: np.ndarray) -> list[Record]:
        pinhole = rr.Pinhole(image_from_camera=intrinsics.matrix,
                             resolution=[intrinsics.width, intrinsics.height],
                             camera_xyz=rr.ViewCoordinates.RDF)
        return [(path, (_transform(pose), pinhole), False)]

    @staticmethod
    def boxes2d(path: str, boxes: np.ndarray, labels: list[str] | None,
                colors: np.ndarray | None) -> list[Record]:
        boxes2d = rr.Boxes2D(array=boxes, array_format=rr.Box2DFormat.XYXY, labels=labels,
                             colors=_rgb(colors))
        return [(path, (boxes2d,), False)]

    @staticmethod
    def lines(path: str, strips: list[np.ndarray], labels: list[str] | None,
              colors: np.ndarray | None) -> list[Record]:
        kind = rr.LineStrips3D if strips[0].shape[1] == 3 else rr.LineStrips2D
        return [(path, (kind(strips, labels=labels, colors=_rgb(colors)),), False)]

    @staticmethod
    def text(path: str, message: str, level: str) -> list[Record]:
        return [(path, (rr.TextLog(message, level=level),), False)]

    @staticmethod
    def scalar(path: str, value: float) -> list[Record]:
        return [(path, (rr.Scalars(value),), False)]


def _open(application_id: str, recording_id: str, name: str, blueprint: rrb.Blueprint,
          sink: Any) -> rr.RecordingStream:
    """A recording stream of its own (not the global one) on ``sink``, with its name and blueprint."""
    stream = rr.RecordingStream(application_id, recording_id=recording_id)
    stream.set_sinks(sink, default_blueprint=blueprint)
    stream.send_recording_name(name)
    return stream


def _transform(pose: np.ndarray) -> rr.Transform3D:
    return rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3])


def _rgb(colors: np.ndarray | None) -> np.ndarray | None:
    """Colours as Rerun reads them: floats in 0..1, or uint8; floats in 0..255 become uint8."""
    if colors is None or colors.dtype.kind != "f" or colors.size == 0 or float(colors.max()) <= 1.0:
        return colors
    return np.clip(colors, 0, 255).astype(np.uint8)


# --- input checks (caller thread, O(1) apart from labels) ----------------------------------------

def _describe(value: object) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    return f"a {type(value).__name__}"


def _path(path: object) -> str:
    if not isinstance(path, str) or not path.strip("/"):
        raise RecorderInputError(f"path: expected a non-empty entity path like 'world/scan', got {path!r}")
    return path


def _rows(name: str, value: object, width: int) -> np.ndarray:
    array = np.asarray(value)
    if array.ndim != 2 or array.shape[1] != width or array.dtype.kind not in "fiu":
        raise RecorderInputError(f"{name}: expected a numeric (N, {width}) array, got {_describe(value)}")
    return array


def _labels(labels: Sequence[str] | None, count: int) -> list[str] | None:
    if labels is None:
        return None
    if isinstance(labels, str) or len(labels) != count:
        raise RecorderInputError(f"labels: expected {count} strings, one per item, got {labels!r:.80}")
    return [str(label) for label in labels]


def _colors(colors: object, count: int) -> np.ndarray | None:
    if colors is None:
        return None
    array = np.asarray(colors)
    single = array.ndim == 1 and array.shape[0] in (3, 4)
    per_item = array.ndim == 2 and array.shape[0] == count and array.shape[1] in (3, 4)
    if not (single or per_item) or array.dtype.kind not in "fiu":
        raise RecorderInputError(f"colors: expected RGB(A) as (3,), (4,), ({count}, 3) or ({count}, 4), "
                                 f"got {_describe(colors)}")
    return array


def _per_item(name: str, value: object, count: int) -> np.ndarray:
    array = np.asarray(value)
    if array.shape != (count,) or array.dtype.kind not in "fiu":
        raise RecorderInputError(f"{name}: expected a numeric ({count},) array, got {_describe(value)}")
    return array


def _radii(radii: float | np.ndarray | None, count: int) -> float | np.ndarray | None:
    if radii is None:
        return None
    if np.ndim(radii) == 0:
        return _number("radii", radii)
    return _per_item("radii", radii, count)


def _number(name: str, value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise RecorderInputError(f"{name}: expected a number, got {value!r:.80}") from None


def _pose(name: str, pose: object) -> np.ndarray:
    array = np.asarray(pose)
    if array.shape != (4, 4) or array.dtype.kind not in "fiu":
        raise RecorderInputError(f"{name}: expected a numeric 4x4 pose, got {_describe(pose)}")
    return array


class _TreeSnapshot:
    """The caller's view of the tree each tick: its shape (one object while it keeps it) and statuses.

    Only two small tuples are made per tick, so a backlog of ticks adds little for the GC to walk.
    """

    def __init__(self) -> None:
        self._nodes: list[py_trees.behaviour.Behaviour] = []
        self._names: list[str] = []
        self._parents: list[int] = []
        self._structure: Structure = ()

    def take(self, root: py_trees.behaviour.Behaviour
             ) -> tuple[Structure, tuple[Status, ...], tuple[str, ...]]:
        nodes, parents = [], []
        stack = [(root, -1)]
        while stack:
            node, parent = stack.pop()
            index = len(nodes)
            nodes.append(node)
            parents.append(parent)
            stack.extend((child, index) for child in reversed(node.children))
        names = [node.name for node in nodes]
        if nodes != self._nodes or parents != self._parents or names != self._names:
            self._nodes, self._parents, self._names = nodes, parents, names
            self._structure = tuple((node.id, name, parent)
                                    for node, name, parent in zip(nodes, names, parents))
        return (self._structure, tuple(node.status for node in nodes),
                tuple(node.feedback_message for node in nodes))


# --- the recorder ------------------------------------------------------------------------------

class RerunRecorder:
    """Records one run to ``path`` (.rrd), optionally live to a viewer; logging never blocks.

    Implements :class:`behaviours.recording.Recorder` for the leaves, plus what the executive
    logs every tick (:meth:`set_time`, :meth:`log_tree`, :meth:`log_blackboard`,
    :meth:`log_robot_state`). Close it (or use it as a context manager) to finish the file.

    ``viewer_url`` (``rerun+http://HOST:PORT/proxy``) also streams to a live viewer, best effort;
    ``max_queue`` bounds the items waiting for the writer (see the module's queue policy);
    ``blueprint`` replaces :func:`missions.blueprint.default_blueprint`; ``close_timeout`` is how
    long :meth:`close` waits for the writer to finish the file.
    """

    def __init__(self, path: Path | str, *, recording_name: str, application_id: str = "spot-compose",
                 viewer_url: str | None = None, max_queue: int = 1024,
                 blueprint: rrb.Blueprint | None = None, close_timeout: float = 30.0):
        path = Path(path)
        if path.suffix != ".rrd":
            raise RecorderInputError(f"path: expected a file ending in .rrd, got {str(path)!r}")
        if not isinstance(max_queue, int) or max_queue < 1:
            raise RecorderInputError(f"max_queue: expected a positive int, got {max_queue!r}")
        if viewer_url is not None and not viewer_url.startswith(_VIEWER_SCHEMES):
            raise RecorderInputError("viewer_url: expected rerun+http://HOST:PORT/proxy (or rerun://, "
                                     f"rerun+https://), got {viewer_url!r}")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.recording_id = str(uuid.uuid4())
        blueprint = blueprint if blueprint is not None else default_blueprint()
        opener = partial(_open, application_id, self.recording_id, recording_name, blueprint)
        open_file = partial(opener, rr.FileSink(path))
        open_viewer = partial(opener, rr.GrpcSink(viewer_url)) if viewer_url is not None else None
        self._converter = _Converter()
        self._tree = _TreeSnapshot()
        self._pipeline = _Pipeline(open_file, open_viewer, max_queue, close_timeout)
        self._close = weakref.finalize(self, self._pipeline.close)
        self._when: When = None
        self._pipeline.submit((None, self._converter.static, ()), essential=True)

    # --- the executive's calls ---

    def set_time(self, tick: int, robot_time: float, wall_time: float) -> None:
        """Set the time stamped on what is logged from now on (any thread): tick, robot and wall seconds."""
        if isinstance(tick, bool) or not isinstance(tick, (int, np.integer)) or tick < 0:
            raise RecorderInputError(f"tick: expected a non-negative int, got {tick!r}")
        robot, wall = _number("robot_time", robot_time), _number("wall_time", wall_time)
        if not (math.isfinite(robot) and math.isfinite(wall)):
            raise RecorderInputError(f"robot_time, wall_time: expected finite seconds, got {robot}, {wall}")
        self._when = (int(tick), robot, wall)

    def log_tree(self, root: py_trees.behaviour.Behaviour | py_trees.trees.BehaviourTree) -> None:
        """Log the tree as a graph coloured by status, and its status changes; never dropped."""
        root = getattr(root, "root", root)
        if not isinstance(root, py_trees.behaviour.Behaviour):
            raise RecorderInputError("root: expected a py_trees Behaviour or BehaviourTree, "
                                     f"got {_describe(root)}")
        self._pipeline.submit((self._when, self._converter.tree, self._tree.take(root)), essential=True)

    def log_blackboard(self, values: Mapping[str, object]) -> None:
        """Log each blackboard value as short text, only when it changed."""
        if not isinstance(values, Mapping):
            raise RecorderInputError(f"values: expected a mapping of key to value, got {_describe(values)}")
        self._submit(self._converter.blackboard, (dict(values),))

    def log_robot_state(self, state: RobotState) -> None:
        """Log body and hand poses, gripper opening, battery, flags, and faults when they change."""
        if not isinstance(state, RobotState):
            raise RecorderInputError(f"state: expected a robot.interface.RobotState, got {_describe(state)}")
        self._submit(self._converter.robot_state, (state,))

    # --- the leaves' calls (behaviours.recording.Recorder) ---

    def points(self, path: str, points: np.ndarray, colors: np.ndarray | None = None,
               radii: float | np.ndarray | None = None, labels: Sequence[str] | None = None) -> None:
        """A 3D point cloud; colours RGB in 0..1 or 0..255."""
        points = _rows("points", points, 3)
        count = len(points)
        self._submit(self._converter.points, (_path(path), points, _colors(colors, count),
                                              _radii(radii, count), _labels(labels, count)))

    def poses(self, path: str, poses: np.ndarray, scores: np.ndarray | None = None,
              length: float = 0.1, labels: Sequence[str] | None = None) -> None:
        """Poses (N, 4, 4) drawn as arrows along their x axis, coloured by ``scores`` if given."""
        poses = np.asarray(poses)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4) or poses.dtype.kind not in "fiu":
            raise RecorderInputError(f"poses: expected an (N, 4, 4) array, got {_describe(poses)}")
        count = len(poses)
        scores = None if scores is None else _per_item("scores", scores, count)
        self._submit(self._converter.poses, (_path(path), poses, scores, _number("length", length),
                                             _labels(labels, count)))

    def arrows(self, path: str, origins: np.ndarray, vectors: np.ndarray,
               colors: np.ndarray | None = None, labels: Sequence[str] | None = None) -> None:
        """3D arrows from ``origins`` along ``vectors``."""
        origins, vectors = _rows("origins", origins, 3), _rows("vectors", vectors, 3)
        if len(origins) != len(vectors):
            raise RecorderInputError(f"origins, vectors: expected as many of each, got {len(origins)} "
                                     f"and {len(vectors)}")
        count = len(origins)
        self._submit(self._converter.arrows, (_path(path), origins, vectors, _colors(colors, count),
                                              _labels(labels, count)))

    def boxes3d(self, path: str, centers: np.ndarray, half_sizes: np.ndarray,
                labels: Sequence[str] | None = None) -> None:
        """Axis-aligned 3D boxes."""
        centers, half_sizes = _rows("centers", centers, 3), _rows("half_sizes", half_sizes, 3)
        if len(centers) != len(half_sizes):
            raise RecorderInputError(f"centers, half_sizes: expected as many of each, got "
                                     f"{len(centers)} and {len(half_sizes)}")
        labels = _labels(labels, len(centers))
        self._submit(self._converter.boxes3d, (_path(path), centers, half_sizes, labels))

    def image(self, path: str, rgb: np.ndarray) -> None:
        """A colour image, (H, W, 3) uint8 RGB."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise RecorderInputError(f"rgb: expected an (H, W, 3) uint8 image, got {_describe(rgb)}")
        self._submit(self._converter.image, (_path(path), rgb))

    def depth(self, path: str, depth: np.ndarray) -> None:
        """A metric depth image (H, W) in metres, 0 = invalid."""
        depth = np.asarray(depth)
        if depth.ndim != 2 or depth.dtype.kind not in "fu":
            raise RecorderInputError(f"depth: expected an (H, W) depth image in metres, "
                                     f"got {_describe(depth)}")
        self._submit(self._converter.depth, (_path(path), depth))

    def camera(self, path: str, intrinsics: CameraIntrinsics, pose: np.ndarray) -> None:
        """A pinhole camera at ``pose`` (map <- optical frame); images under ``path`` show in 3D."""
        if not isinstance(intrinsics, CameraIntrinsics):
            raise RecorderInputError(f"intrinsics: expected a CameraIntrinsics, got {_describe(intrinsics)}")
        self._submit(self._converter.camera, (_path(path), intrinsics, _pose("pose", pose)))

    def boxes2d(self, path: str, boxes_xyxy: np.ndarray, labels: Sequence[str] | None = None,
                colors: np.ndarray | None = None) -> None:
        """2D boxes in pixel coordinates (x0, y0, x1, y1)."""
        boxes = _rows("boxes_xyxy", boxes_xyxy, 4)
        count = len(boxes)
        self._submit(self._converter.boxes2d,
                     (_path(path), boxes, _labels(labels, count), _colors(colors, count)))

    def lines(self, path: str, strips: Sequence[np.ndarray], labels: Sequence[str] | None = None,
              colors: np.ndarray | None = None) -> None:
        """Line strips, each (K, 3) in the map frame or (K, 2) in an image's pixels (all alike)."""
        strips = [np.asarray(strip) for strip in strips]
        if not strips:
            raise RecorderInputError("strips: expected at least one line strip, got none")
        first = strips[0]
        dims = first.shape[1] if first.ndim == 2 and first.shape[1] in (2, 3) else 3
        strips = [_rows(f"strips[{index}]", strip, dims) for index, strip in enumerate(strips)]
        if any(len(strip) < 2 for strip in strips):
            raise RecorderInputError("strips: expected at least two points in every strip")
        count = len(strips)
        self._submit(self._converter.lines, (_path(path), [s.astype(np.float32) for s in strips],
                                             _labels(labels, count), _colors(colors, count)))

    def text(self, path: str, message: str, level: str = "INFO") -> None:
        """A line of the text log; ``level`` one of TRACE, DEBUG, INFO, WARN(ING), ERROR, CRITICAL."""
        normal = _LEVEL_ALIASES.get(str(level).upper(), str(level).upper())
        if normal not in LEVELS:
            raise RecorderInputError(f"level: expected one of {', '.join(LEVELS)}, got {level!r}")
        item = (self._when, self._converter.text, (_path(path), str(message), normal))
        self._pipeline.submit(item, essential=normal in _ESSENTIAL_LEVELS)

    def scalar(self, path: str, value: float) -> None:
        """A number plotted over time."""
        self._submit(self._converter.scalar, (_path(path), _number("value", value)))

    # --- lifetime ---

    @property
    def dropped(self) -> int:
        """Items dropped from the recording because the queue was full."""
        return self._pipeline.file_lane.dropped

    @property
    def viewer_dropped(self) -> int:
        """Items the live viewer missed because it fell behind (0 without a viewer)."""
        lane = self._pipeline.viewer_lane
        return lane.dropped if lane is not None else 0

    @property
    def errors(self) -> int:
        """Items that failed to convert or log (each was logged as an exception)."""
        lane = self._pipeline.viewer_lane
        return self._pipeline.file_lane.errors + (lane.errors if lane is not None else 0)

    @property
    def closed(self) -> bool:
        return self._pipeline.closed

    def flush(self, timeout: float = 10.0) -> bool:
        """Wait until everything queued so far is in the file; False if that took over ``timeout``."""
        return self._pipeline.flush(timeout)

    @contextmanager
    def writer_paused(self) -> Iterator[None]:
        """Hold the file writer while inside (calls keep queueing, then drop): for tests and bursts."""
        with self._pipeline.file_lane.paused():
            yield

    def close(self) -> None:
        """Write what is queued, finish the file and the viewer stream; later calls do nothing."""
        self._close()

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _submit(self, convert: Callable[..., list[Record]], args: tuple) -> None:
        self._pipeline.submit((self._when, convert, args), essential=False)
