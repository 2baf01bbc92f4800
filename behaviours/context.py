"""What leaves get at ``setup()``: the robot, the recorder, a worker pool and perception backends."""

from __future__ import annotations

import concurrent.futures
import threading
import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Callable

from behaviours.recording import NullRecorder, Recorder
from robot.interface import Robot


class Workers:
    """A small thread pool for perception jobs that knows whether any job is still running.

    The executive uses :meth:`busy` to keep simulated time honest: while a job computes, ticks
    follow the wall clock so compute time shows up as robot time.
    """

    def __init__(self, max_workers: int = 2):
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers, thread_name_prefix="skill")
        self._running = 0
        self._lock = threading.Lock()
        self._idle = threading.Condition(self._lock)
        self.timings: dict[str, list[float]] = defaultdict(list)  # label -> wall seconds per job

    def submit(self, label: str, function: Callable[..., Any], *args: Any,
               **kwargs: Any) -> concurrent.futures.Future:
        """Run ``function`` in a worker; its wall time is kept under ``label``."""
        with self._lock:
            self._running += 1
        future = self._pool.submit(self._timed, label, function, args, kwargs)
        future.add_done_callback(self._done)  # also called when a queued job is cancelled
        return future

    def _timed(self, label: str, function: Callable[..., Any], args: tuple, kwargs: dict) -> Any:
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            with self._lock:
                self.timings[label].append(time.perf_counter() - start)

    def _done(self, _future: concurrent.futures.Future) -> None:
        with self._lock:
            self._running -= 1
            if self._running == 0:
                self._idle.notify_all()

    def busy(self) -> bool:
        with self._lock:
            return self._running > 0

    def wait_idle(self, timeout: float) -> bool:
        """Wait until no job is running, at most ``timeout`` seconds; True if none is."""
        with self._lock:
            return self._idle.wait_for(lambda: self._running == 0, timeout)

    def shutdown(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _set_event() -> threading.Event:
    event = threading.Event()
    event.set()
    return event


@dataclass
class Perception:
    """The perception backends a mission uses; each is built by its factory, once, when a leaf first
    asks for it (in a ``Compute`` job, so a run starts ticking while models load)."""

    factories: dict[str, Callable[[], Any]] = field(default_factory=dict)
    _built: dict[str, Any] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _idle: threading.Event = field(default_factory=_set_event)  # clear while a backend is being built

    def get(self, name: str) -> Any:
        """The backend called ``name`` (e.g. "text_encoder", "grasp_estimator")."""
        with self._lock:
            if name not in self._built:
                if name not in self.factories:
                    raise KeyError(f"no perception backend {name!r}; configured: {sorted(self.factories)}")
                self._idle.clear()
                try:
                    self._built[name] = self.factories[name]()
                finally:
                    self._idle.set()
            return self._built[name]

    def wait_for_builds(self) -> bool:
        """Wait while a backend is being built (loading a model is set-up, not mission time: the
        simulated clock waits for it); True if one was."""
        if self._idle.is_set():
            return False
        self._idle.wait()
        return True


@dataclass
class Resources:
    """Everything a leaf may use besides the blackboard."""

    robot: Robot
    recorder: Recorder = field(default_factory=NullRecorder)
    workers: Workers = field(default_factory=Workers)
    perception: Perception = field(default_factory=Perception)

