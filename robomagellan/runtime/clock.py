"""Time for every module: one clock API over a virtual or a wall-clock event loop.

Modules never read ``time.*`` or call ``asyncio.sleep`` directly; they ask the
runtime's :class:`Clock`. In simulation the event loop itself runs on virtual
time (:class:`VirtualTimeLoop`): when nothing is ready to run, time jumps to
the earliest scheduled timer instead of waiting. "Nothing is ready" is exactly
the moment every task has reacted to the last event, so a run is a pure
function of its inputs and seed, and a headless run goes as fast as the CPU
allows. On the real robot (or when pacing a simulation for live viewing) the
same API reads the loop's monotonic wall clock.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextvars
import heapq
import itertools
import selectors
import sys
import time as _walltime
import types
from collections.abc import AsyncIterator, Callable
from typing import Any


#: the Python versions whose asyncio internals the virtual loop was written against and is tested on. There,
#: and only if asyncio's handles still have exactly the fields :func:`_fill_handle` sets (checked once, at
#: import: :func:`_handles_as_known`), the loop builds its timer and ready handles itself (a handle is made for
#: every sleep and every wake-up); anywhere else it uses asyncio's own constructors - the same runs, a little
#: slower. ``requires-python`` (pyproject.toml) says where the package runs at all.
KNOWN_ASYNCIO = ((3, 11), (3, 12), (3, 13))
#: the event-loop attributes the virtual loop reads and sets (every CPython asyncio since 3.8 has them)
_LOOP_INTERNALS = ("_ready", "_scheduled", "_stopping", "_clock_resolution", "_selector", "_closed", "_debug",
                   "_check_closed")


@types.coroutine
def _yield_once():
    """Give the other tasks one turn (``asyncio.sleep(0)``'s own bare yield)."""
    yield


def _wake(future: asyncio.Future) -> None:
    if not future.done():  # the sleeper may have been cancelled meanwhile
        future.set_result(None)


class SimulationStalled(RuntimeError):
    """Every task waits on something that no timer or thread will ever resolve."""


class _VirtualSelector(selectors.BaseSelector):
    """A selector that, instead of blocking, lets its loop jump virtual time.

    Real file descriptors (a serial port used alongside a simulation) are
    still polled, without blocking, on every turn of the loop. The loop's
    own self-pipe, when it is all there is, is drained only every
    ``SELF_PIPE_POLL`` turns: nothing the simulation runs writes to it
    (callbacks from other threads are queued by ``call_soon_threadsafe``
    itself, the pipe only wakes a blocked loop, and this one never blocks),
    and a system call per turn was ~3 % of a run.
    """

    SELF_PIPE_POLL = 64

    def __init__(self, loop: "VirtualTimeLoop") -> None:
        self._real = selectors.DefaultSelector()
        self._loop = loop
        self._registered = 0
        self._turns = 0

    def register(self, fileobj, events, data=None):  # noqa: D102 - selector protocol
        key = self._real.register(fileobj, events, data)
        self._registered += 1
        return key

    def unregister(self, fileobj):  # noqa: D102
        key = self._real.unregister(fileobj)
        self._registered -= 1
        return key

    def modify(self, fileobj, events, data=None):  # noqa: D102
        return self._real.modify(fileobj, events, data)

    def get_key(self, fileobj):  # noqa: D102
        return self._real.get_key(fileobj)

    def get_map(self):  # noqa: D102
        return self._real.get_map()

    def close(self) -> None:  # noqa: D102
        self._real.close()

    def select(self, timeout: float | None = None):  # noqa: D102
        self._turns += 1
        if self._registered > 1 or self._turns % self.SELF_PIPE_POLL == 0:
            events = self._real.select(0)
        else:
            events = []
        if events or timeout == 0:
            return events
        # Everything due at the current instant has run: this is the settled
        # point where offloaded results are handed back, in submission order.
        if self._loop._deliver_due_jobs():
            return []
        if timeout is None:
            if self._loop._has_pending_jobs():
                return self._real.select(None)
            raise SimulationStalled(
                "simulation stalled: every task is waiting and no timer is scheduled"
            )
        return self._loop._advance(timeout, self._real)


def whole_nanoseconds(t: float) -> float:
    """``t`` on the nanosecond grid: the float nearest a whole number of nanoseconds."""
    return round(t * 1e9) / 1e9


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """An asyncio loop whose ``time()`` is simulation time, starting at 0.

    ``realtime_factor`` paces virtual time against the wall clock (1.0 = real
    time, 2.0 = twice as fast); ``None`` runs as fast as possible. Pacing never
    changes what happens, only when you see it.

    Its time moves on whole nanoseconds (:func:`whole_nanoseconds`): a timer
    asked for ``0.15000000000000002`` is due at ``0.15``, within the loop's
    resolution of 1 ns. ROS and MCAP keep time in integer nanoseconds, so
    every time and stamp of a simulated run survives a recording exactly, and
    a replay publishes each message at the very instant it was published.
    """

    def __init__(self, realtime_factor: float | None = None) -> None:
        self._now = 0.0
        self._pending_jobs: list[_OffloadedJob] = []
        self._due_jobs: list[_OffloadedJob] = []
        if realtime_factor is not None and not realtime_factor > 0:
            raise ValueError(f"realtime_factor must be > 0, got {realtime_factor!r}")
        self._factor = realtime_factor
        self._wall_anchor: tuple[float, float] | None = None  # (virtual, wall)
        self._sequence = itertools.count()
        super().__init__(selector=_VirtualSelector(self))
        missing = [name for name in _LOOP_INTERNALS if not hasattr(self, name)]
        if missing:
            raise RuntimeError(f"the virtual-time loop does not support this Python's asyncio (Python "
                               f"{sys.version.split()[0]} lacks {', '.join(missing)}): use Python "
                               f"{' to '.join('.'.join(map(str, v)) for v in (KNOWN_ASYNCIO[0], KNOWN_ASYNCIO[-1]))}")

    def time(self) -> float:
        return self._now

    def call_at(self, when, callback, *args, context=None):
        """Schedule like asyncio does, but timers due at the same instant fire
        in the order they were set (asyncio's heap leaves ties unordered).

        The instant is the nanosecond: ``0.6`` and ``0.6000000000000001`` (12
        ticks of 0.05 s) are one, so which of two tasks wakes first never
        depends on how each computed its deadline - the order a replay
        reproduces from a recording's nanosecond times.
        """
        self._check_closed()
        when = round(when * 1e9) / 1e9  # whole_nanoseconds, inline: every sleep comes through here
        timer = _OrderedTimerHandle(when, callback, args, self, context, next(self._sequence))
        if timer._source_traceback:
            del timer._source_traceback[-1]
        heapq.heappush(self._scheduled, timer)
        timer._scheduled = True
        return timer

    def call_soon(self, callback, *args, context=None):
        """asyncio's ``call_soon``, with the handle built in one call (every task wake-up makes one)."""
        if self._debug or not _FAST_HANDLES:
            return super().call_soon(callback, *args, context=context)
        if self._closed:
            self._check_closed()
        handle = _ReadyHandle(callback, args, self, context)
        self._ready.append(handle)
        return handle

    def _alone_until(self, when: float) -> bool:
        """Whether the running task may jump the clock to ``when`` itself, the same run as sleeping.

        True when, were it to sleep until ``when``, the loop's next turn would
        be exactly this: nothing ready, no offloaded result to hand back, no
        real descriptor to poll, no stop asked, and no timer due before
        ``when`` or with it (one within the clock's resolution after it fires
        in the same turn, so that too leaves the task to sleep). The
        simulator's physics (100 Hz) is alone like this at most of its ticks.
        Never on a paced loop: there the wait for the wall clock is the point.
        """
        if self._ready or self._stopping or self._due_jobs or self._factor is not None:
            return False
        if self._selector._registered > 1:  # type: ignore[attr-defined]  # a real descriptor beside the self-pipe
            return False
        scheduled = self._scheduled
        return not scheduled or scheduled[0]._when >= when + self._clock_resolution

    def _advance(self, timeout: float, real: selectors.BaseSelector):
        target = self._now + timeout
        if self._scheduled:
            # Land exactly on the timer's deadline, free of rounding.
            target = max(self._now, self._scheduled[0]._when)
        if self._factor is not None:
            if self._wall_anchor is None:
                self._wall_anchor = (self._now, _walltime.monotonic())
            v0, w0 = self._wall_anchor
            wait = w0 + (target - v0) / self._factor - _walltime.monotonic()
            if wait > 0:
                events = real.select(wait)
                if events:
                    return events  # woken early: time has not reached target yet
            elif wait < -1.0:
                # Fell behind by more than a second (slow machine): re-anchor
                # instead of racing to catch up.
                self._wall_anchor = (target, _walltime.monotonic())
        self._now = whole_nanoseconds(target)
        return []

    # Offloaded work (see Clock.offload) -----------------------------------

    def _has_pending_jobs(self) -> bool:
        return bool(self._pending_jobs)

    def _deliver_due_jobs(self) -> bool:
        if not self._due_jobs:
            return False
        # Emptied in place, not replaced: a pending job's timer appends to this very list.
        due = list(self._due_jobs)
        self._due_jobs.clear()
        # Virtual time is held here, whatever the machine's speed.
        concurrent.futures.wait([job.work for job in due])
        for job in due:
            self._pending_jobs.remove(job)
            self.call_soon(job.hand_back)
        return True


class _OrderedTimerHandle(asyncio.TimerHandle):
    __slots__ = ("_seq",)

    def __init__(self, when, callback, args, loop, context, seq):
        if loop._debug or not _FAST_HANDLES:
            super().__init__(when, callback, args, loop, context=context)
        else:
            # TimerHandle.__init__'s fields, set here (a timer is made for every sleep);
            # tests/runtime/test_clock.py checks they match what asyncio's own __init__ sets.
            _fill_handle(self, callback, args, loop, context)
            self._when = when
            self._scheduled = False
        self._seq = seq

    # heapq calls these on every push and pop: kept to a few attribute reads.
    # Every timer of a VirtualTimeLoop is one of these (call_at makes them all).
    def __lt__(self, other):
        when, other_when = self._when, other._when
        return when < other_when or (when == other_when and self._seq < other._seq)

    def __le__(self, other):
        return self < other or self.__eq__(other)

    def __gt__(self, other):
        return not self <= other

    def __ge__(self, other):
        return not self < other


class _ReadyHandle(asyncio.Handle):
    """asyncio's ``Handle`` made in one call, for a loop not in debug mode (see ``call_soon``)."""

    __slots__ = ()

    def __init__(self, callback, args, loop, context):
        _fill_handle(self, callback, args, loop, context)


def _fill_handle(handle: asyncio.Handle, callback, args, loop, context) -> None:
    """``asyncio.Handle.__init__``'s fields outside debug mode, without its checks and its traceback."""
    handle._context = contextvars.copy_context() if context is None else context
    handle._loop = loop
    handle._callback = callback
    handle._args = args
    handle._cancelled = False
    handle._repr = None
    handle._source_traceback = None


def _handles_as_known() -> bool:
    """Whether this Python is one of ``KNOWN_ASYNCIO`` and its handles hold exactly what ``_fill_handle`` sets."""
    if sys.version_info[:2] not in KNOWN_ASYNCIO:
        return False

    class _QuietLoop:  # what Handle.__init__ asks of its loop
        @staticmethod
        def get_debug() -> bool:
            return False

    def fields(handle: asyncio.Handle) -> dict[str, object]:
        slots = (name for cls in type(handle).__mro__ for name in getattr(cls, "__slots__", ()))
        return {name: getattr(handle, name, _MISSING) for name in slots if name != "__weakref__"}

    loop, context = _QuietLoop(), contextvars.copy_context()
    try:
        theirs = asyncio.Handle(print, ("a",), loop, context)  # type: ignore[arg-type]
        ours = asyncio.Handle.__new__(asyncio.Handle)
        _fill_handle(ours, print, ("a",), loop, context)
    except Exception:  # a constructor asking for more than these fields
        return False
    return fields(ours) == fields(theirs)


_MISSING = object()
#: build handles by hand (see ``KNOWN_ASYNCIO``)
_FAST_HANDLES = _handles_as_known()


class _OffloadedJob:
    __slots__ = ("work", "result", "hand_back")

    def __init__(self, work: concurrent.futures.Future, result: asyncio.Future) -> None:
        self.work = work
        self.result = result
        self.hand_back: Callable[[], None] = self._hand_back

    def _hand_back(self) -> None:
        if self.result.done():  # the awaiting task was cancelled
            return
        exc = self.work.exception()
        if exc is not None:
            self.result.set_exception(exc)
        else:
            self.result.set_result(self.work.result())


class Clock:
    """The runtime clock: seconds since the runtime started.

    It reads the running loop's time, so the same code runs on virtual time
    (simulation) and on the wall clock (hardware, live viewing).
    """

    def __init__(self) -> None:
        self._origin: float | None = None
        self._epoch_origin_ns: int | None = None
        self._executor: concurrent.futures.ThreadPoolExecutor | None = None
        # The virtual loop the runtime started on, remembered so that ``now()``
        # (called thousands of times per simulated second) is an attribute read
        # and a subtraction until close(); on the wall clock it reads the running loop.
        self._virtual_loop: VirtualTimeLoop | None = None

    def _loop(self) -> asyncio.AbstractEventLoop:
        loop = asyncio.get_running_loop()
        if self._origin is None:
            self._set_origin(loop)
        return loop

    def _set_origin(self, loop: asyncio.AbstractEventLoop) -> None:
        self._origin = loop.time()
        self._epoch_origin_ns = 0 if isinstance(loop, VirtualTimeLoop) else _walltime.time_ns()

    def start(self) -> None:
        """Set time zero to now; called by the runtime when its loop starts."""
        loop = asyncio.get_running_loop()
        self._set_origin(loop)
        self._virtual_loop = loop if isinstance(loop, VirtualTimeLoop) else None

    @property
    def epoch_origin_ns(self) -> int | None:
        """What runtime time zero is as a Unix time, in nanoseconds (None before the clock starts).

        On the wall clock (the robot) it is the wall time when the run started,
        so that what leaves the run - a bag's stamps, a recording's timeline -
        carries the day's real dates. On virtual time it is 0: a simulated run
        keeps its own time from zero, as ROS's simulated clock (``/clock``,
        ``use_sim_time``) does, so that the same seed gives the same stamps.
        The runtime's own time stays the monotonic seconds since the start
        (an NTP step on the robot cannot move a timer).
        """
        return self._epoch_origin_ns

    @property
    def simulated(self) -> bool:
        """True when time is virtual (the loop jumps instead of waiting)."""
        return isinstance(asyncio.get_running_loop(), VirtualTimeLoop)

    def now(self) -> float:
        """Seconds since the runtime started."""
        loop = self._virtual_loop
        if loop is not None:
            # Started on a virtual loop (bound until close()): its time, without asking asyncio for the
            # running loop (~0.5 us a call, and now() is called on every publish and every tick).
            return loop._now - self._origin  # type: ignore[operator]
        loop = self._loop()
        return loop.time() - self._origin  # type: ignore[operator]

    async def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of runtime time (virtual in simulation)."""
        await asyncio.sleep(max(0.0, seconds))

    async def sleep_until(self, t: float) -> None:
        """Wait until the runtime clock reads ``t``."""
        loop = self._virtual_loop
        if loop is not None:  # the short path Rate takes: the same wake-up, fewer layers (a replay sleeps per message)
            await self._sleep_until_virtual(loop, t)
            return
        await asyncio.sleep(max(0.0, t - self.now()))

    async def _sleep_until_virtual(self, loop: "VirtualTimeLoop", t: float) -> None:
        """``sleep_until`` on the started virtual loop, without its layers of calls.

        The arithmetic is ``asyncio.sleep``'s to the last bit (the deadline is
        ``loop.time() + (t - now())``), and so is the path: a deadline already
        reached yields once, as ``asyncio.sleep(0)`` does. A task alone until
        its deadline (see ``VirtualTimeLoop._alone_until``) moves the clock
        there without sleeping: the loop would have done only that.
        """
        loop_time = loop._now
        delay = t - (loop_time - self._origin)  # type: ignore[operator]
        if delay <= 0.0:
            await _yield_once()
            return
        when = loop_time + delay
        if loop._alone_until(when):
            # Nothing else would run before the timer fired: go there straight (the loop would
            # only jump its clock to the deadline and wake this task; no wake-up is the same run).
            loop._now = whole_nanoseconds(when)
            return
        future = loop.create_future()
        timer = loop.call_at(when, _wake, future)
        try:
            await future
        except BaseException:  # cancelled while asleep; woken normally, the timer has already fired
            timer.cancel()
            raise

    def rate(self, hz: float) -> "Rate":
        """A periodic schedule at ``hz``: ``async for tick in clock.rate(20): ...``."""
        return Rate(self, hz)

    async def offload(self, fn: Callable[..., Any], *args: Any, latency: float = 0.0) -> Any:
        """Run ``fn(*args)`` off the event loop and return its result.

        In simulation the result is handed back exactly ``latency`` seconds of
        virtual time after the request, whatever the machine's speed: virtual
        time runs on (the controller keeps ticking) until then, and is held at
        that instant if the work is not done yet. On the wall clock the work
        simply runs concurrently and returns when it finishes (never earlier
        than ``latency``).

        Where it runs: in a worker thread, except on an unpaced virtual loop
        (a headless simulation, as fast as the CPU allows), where it runs at
        once on the loop's thread. There virtual time does not move while it
        runs, so the run is the same; a thread would only add the hand-over
        and contend for the interpreter (measured: a vision-bound run ~15 %
        faster without it). A paced loop keeps the thread, so what is
        shown stays smooth while a route is computed.
        """
        loop = self._loop()
        if isinstance(loop, VirtualTimeLoop) and loop._factor is None:
            work: concurrent.futures.Future = concurrent.futures.Future()
            try:
                work.set_result(fn(*args))
            except Exception as exc:  # handed back at the latency, as from a thread
                work.set_exception(exc)
        else:
            if self._executor is None:
                self._executor = concurrent.futures.ThreadPoolExecutor(
                    max_workers=2, thread_name_prefix="offload"
                )
            work = self._executor.submit(fn, *args)
        if not isinstance(loop, VirtualTimeLoop):
            started = loop.time()
            result = await asyncio.wrap_future(work)
            await asyncio.sleep(max(0.0, latency - (loop.time() - started)))
            return result
        job = _OffloadedJob(work, loop.create_future())
        loop._pending_jobs.append(job)
        handle = loop.call_later(max(0.0, latency), loop._due_jobs.append, job)
        try:
            return await job.result
        finally:
            handle.cancel()
            if job in loop._due_jobs:
                loop._due_jobs.remove(job)
            if job in loop._pending_jobs and not job.result.done():
                # Cancelled before delivery: let the work finish unobserved.
                loop._pending_jobs.remove(job)

    def close(self) -> None:
        """Release the offload worker threads (and forget the loop: the run is over)."""
        self._virtual_loop = None
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None


class Rate:
    """Absolute-deadline periodic timer: tick k fires at start + k / hz, no drift.

    Each tick's time is given on the nanosecond grid (``0.15``, not
    ``0.15000000000000002``): the time the virtual clock reads at it, and a
    stamp a recording keeps exactly.

    When a tick's work overruns the period, the missed deadlines are skipped
    (counted in ``missed``) rather than fired in a burst.
    """

    def __init__(self, clock: Clock, hz: float) -> None:
        if not hz > 0:
            raise ValueError(f"rate must be > 0 Hz, got {hz!r}")
        self.clock = clock
        self.period = 1.0 / hz
        self.missed = 0
        self._start: float | None = None
        self._k = 0

    async def sleep(self) -> float:
        """Wait for the next tick; returns its scheduled time."""
        now = self.clock.now()
        if self._start is None:
            self._start = now
            self._k = 0
            return now
        self._k += 1
        deadline = self._start + self._k * self.period
        if deadline < now - 1e-12:
            behind = int((now - deadline) / self.period)
            self.missed += behind
            self._k += behind
            deadline = self._start + self._k * self.period
            if deadline < now - 1e-12:
                self._k += 1
                self.missed += 1
                deadline = self._start + self._k * self.period
        clock = self.clock
        loop = clock._virtual_loop
        if loop is not None:
            await clock._sleep_until_virtual(loop, deadline)
        else:
            await clock.sleep_until(deadline)
        # the tick's time on the nanosecond grid, as the virtual clock reads it then (VirtualTimeLoop)
        return whole_nanoseconds(deadline)

    def __aiter__(self) -> AsyncIterator[float]:
        return self._ticks()

    async def _ticks(self) -> AsyncIterator[float]:
        while True:
            yield await self.sleep()
