"""In-process publish/subscribe with named, typed topics.

Every topic keeps its latest message and when it was published, so a reader
(a condition, a watchdog) can ask "what is the value now, and how old is it"
without holding a queue: :meth:`Bus.latest` is the one way to ask.
Subscribers that want every message get an async iterator over a bounded
keep-last-N queue: a slow subscriber loses the oldest messages (and the
loss is counted), it never blocks a publisher or grows memory. Delivery is
in publish order. A topic's type is fixed when it is first advertised or
subscribed; publishing anything else is an error raised at the publisher,
where the mistake is.
"""

from __future__ import annotations

import asyncio
import logging
import re
import traceback
from collections import deque
from collections.abc import Callable
from typing import Any, Generic, TypeVar

from .clock import Clock

T = TypeVar("T")
log = logging.getLogger("robomagellan.bus")

_TOPIC_NAME = re.compile(r"^/(?:[A-Za-z_][A-Za-z0-9_]*)(?:/[A-Za-z_0-9][A-Za-z0-9_]*)*$")


class BusError(Exception):
    """A misuse of the bus: bad topic name, or a type that does not match."""


class TopicTypeError(BusError, TypeError):
    """A message of the wrong type was published on a topic."""


class Latest(Generic[T]):
    """A topic's latest message, when the bus got it, and how old its reading is.

    ``age`` counts from the message's own ``stamp`` (when the reading was
    taken) to the runtime clock's now, not from its publication: a detection
    published after the work on its frame is as old as the frame.
    ``received`` is the publication's time, for a reader that watches
    whether a publisher is still alive.
    """

    __slots__ = ("message", "received", "_clock")

    def __init__(self, message: T, received: float, clock: Clock) -> None:
        self.message = message
        self.received = received
        self._clock = clock

    def __repr__(self) -> str:
        return f"Latest({self.message!r}, received={self.received!r})"

    @property
    def stamp(self) -> float:
        """When the reading was taken (the message's ``stamp``, runtime-clock seconds)."""
        return self.message.stamp  # type: ignore[attr-defined]

    @property
    def age(self) -> float:
        """Seconds from the reading's stamp to now."""
        return self._clock.now() - self.message.stamp  # type: ignore[attr-defined]

    def fresh(self, timeout: float) -> T | None:
        """The message if its reading is at most ``timeout`` seconds old now, else None (it says nothing about now)."""
        return self.message if self.age <= timeout else None


class Subscription(Generic[T]):
    """A bounded queue of a topic's messages, read with ``async for``.

    Keeps the newest ``maxlen`` messages; older ones are dropped and counted
    in ``dropped``. ``close()`` (or the bus shutting down) ends the iteration.
    """

    __slots__ = ("topic", "_queue", "dropped", "received", "_waiter", "_closed")

    def __init__(self, topic: "_Topic[T]", maxlen: int) -> None:
        self.topic = topic
        self._queue: deque[T] = deque(maxlen=maxlen)
        self.dropped = 0
        self.received = 0
        self._waiter: asyncio.Future | None = None
        self._closed = False

    def _push(self, message: T) -> None:
        q = self._queue
        if len(q) == q.maxlen:
            self.dropped += 1
        q.append(message)
        self.received += 1
        w = self._waiter
        if w is not None and not w.done():
            w.set_result(None)

    def __aiter__(self) -> "Subscription[T]":
        return self

    async def __anext__(self) -> T:
        while not self._queue:
            if self._closed:
                raise StopAsyncIteration
            self._waiter = asyncio.get_running_loop().create_future()
            try:
                await self._waiter
            finally:
                self._waiter = None
        return self._queue.popleft()

    async def get(self) -> T:
        """Wait for and return the next message."""
        return await self.__anext__()

    def drain(self) -> list[T]:
        """Return (and remove) every queued message without waiting."""
        items = list(self._queue)
        self._queue.clear()
        return items

    def __len__(self) -> int:
        return len(self._queue)

    def close(self) -> None:
        """Unsubscribe; a pending ``async for`` ends after the queued messages."""
        if self._closed:
            return
        self._closed = True
        self.topic._remove(self)
        w = self._waiter
        if w is not None and not w.done():
            w.set_result(None)


class _Topic(Generic[T]):
    __slots__ = ("name", "type", "latest_message", "latest_time", "subscriptions", "listeners",
                 "listeners_now", "passive", "published", "_bus")

    def __init__(self, bus: "Bus", name: str, type_: type[T]) -> None:
        self._bus = bus
        self.name = name
        self.type = type_
        # The latest message and its time; a Latest is made only when someone asks
        # (most messages are replaced before anyone reads them through ``Bus.latest``).
        self.latest_message: T | None = None
        self.latest_time: float | None = None
        self.subscriptions: list[Subscription[T]] = []
        self.listeners: list[Callable[[T], None]] = []
        #: a snapshot of ``listeners`` for delivery (a listener may unsubscribe while it is called)
        self.listeners_now: tuple[Callable[[T], None], ...] = ()
        #: how many of the listeners are passive (they do not ask for the messages: see Bus.listen)
        self.passive = 0
        self.published = 0

    def _remove(self, sub: Subscription[T]) -> None:
        if sub in self.subscriptions:
            self.subscriptions.remove(sub)


class Publisher(Generic[T]):
    """A typed handle for publishing on one topic (the fast path)."""

    __slots__ = ("_topic", "_bus")

    def __init__(self, bus: "Bus", topic: _Topic[T]) -> None:
        self._bus = bus
        self._topic = topic

    @property
    def name(self) -> str:
        return self._topic.name

    def publish(self, message: T) -> None:
        self._bus._deliver(self._topic, message)


class Bus:
    """The runtime's message bus. See the module docstring for its semantics."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._topics: dict[str, _Topic[Any]] = {}
        self._closed = False
        #: called with (topic name, listener, exception, traceback text) when a
        #: listener raises; the runtime turns it into a diagnostic.
        self.on_listener_error: Callable[[str, Callable, BaseException, str], None] | None = None

    # Declaring ---------------------------------------------------------------

    def _topic(self, name: str, type_: type[T]) -> _Topic[T]:
        topic = self._topics.get(name)
        if topic is None:
            if not isinstance(name, str) or not _TOPIC_NAME.match(name):
                raise BusError(
                    f"bad topic name {name!r}: use ROS-style names such as '/odom' or '/sonar/front_left'"
                )
            if not isinstance(type_, type):
                raise BusError(f"topic {name}: the message type must be a class, got {type_!r}")
            topic = _Topic(self, name, type_)
            self._topics[name] = topic
        elif topic.type is not type_:
            raise TopicTypeError(
                f"topic {name} carries {topic.type.__name__}, not {getattr(type_, '__name__', type_)}"
            )
        return topic

    def advertise(self, name: str, type_: type[T]) -> Publisher[T]:
        """Declare that you publish ``type_`` on ``name``; returns a publisher."""
        return Publisher(self, self._topic(name, type_))

    def subscribe(self, name: str, type_: type[T], maxlen: int = 10) -> Subscription[T]:
        """A keep-last-``maxlen`` queue of the topic's future messages."""
        if maxlen < 1:
            raise BusError(f"subscription to {name}: maxlen must be >= 1, got {maxlen}")
        topic = self._topic(name, type_)
        sub = Subscription(topic, maxlen)
        if self._closed:
            sub._closed = True
        else:
            topic.subscriptions.append(sub)
        return sub

    def listen(self, name: str, type_: type[T], callback: Callable[[T], None], *,
               passive: bool = False) -> Callable[[], None]:
        """Call ``callback(message)`` synchronously on every publish.

        For cheap bookkeeping (latching a flag, counting); an exception in the
        callback is logged and reported, never raised into the publisher.
        A ``passive`` listener (a viewer, a recorder) takes what is published
        but does not ask for it: :meth:`has_subscribers` does not count it, so
        watching a run never changes what is made in it.
        Returns the unsubscribe callable.
        """
        topic = self._topic(name, type_)
        topic.listeners.append(callback)
        topic.listeners_now = tuple(topic.listeners)
        topic.passive += passive

        def unsubscribe() -> None:
            if callback in topic.listeners:
                topic.listeners.remove(callback)
                topic.listeners_now = tuple(topic.listeners)
                topic.passive -= passive

        return unsubscribe

    # Publishing --------------------------------------------------------------

    def publish(self, name: str, message: Any) -> None:
        """Publish on ``name``; the topic is declared with the message's type if new."""
        topic = self._topics.get(name)
        if topic is None:
            topic = self._topic(name, type(message))
        self._deliver(topic, message)

    def _deliver(self, topic: _Topic[T], message: T) -> None:
        if type(message) is not topic.type and not isinstance(message, topic.type):
            raise TopicTypeError(
                f"topic {topic.name} carries {topic.type.__name__}; "
                f"cannot publish {type(message).__name__}"
            )
        topic.latest_message = message
        topic.latest_time = self._clock.now()
        topic.published += 1
        for sub in topic.subscriptions:
            sub._push(message)
        if topic.listeners_now:
            for callback in topic.listeners_now:
                try:
                    callback(message)
                except Exception as exc:  # isolate the listener from the publisher
                    text = traceback.format_exc()
                    log.error("listener %r on %s raised:\n%s", callback, topic.name, text)
                    if self.on_listener_error is not None:
                        self.on_listener_error(topic.name, callback, exc, text)

    # Reading -----------------------------------------------------------------

    def latest(self, name: str) -> Latest[Any] | None:
        """The latest message on ``name``, when it was published and its reading's age now; None if none yet.

        The one way to read a topic's value now (a condition, a control
        loop's inputs): a reading's meaning depends on its age, so the two
        come together.
        """
        topic = self._topics.get(name)
        if topic is None or topic.latest_time is None:
            return None
        return Latest(topic.latest_message, topic.latest_time, self._clock)  # type: ignore[arg-type]

    def has_subscribers(self, name: str) -> bool:
        """True when a message published on ``name`` now would reach someone (a subscription or a listener).

        A publisher whose messages are costly to make may skip them while
        nobody wants them, as a camera driver skips frames without subscribers.
        Passive listeners do not count.
        """
        topic = self._topics.get(name)
        return topic is not None and bool(topic.subscriptions or len(topic.listeners) > topic.passive)

    def topic_type(self, name: str) -> type | None:
        topic = self._topics.get(name)
        return None if topic is None else topic.type

    def topics(self) -> dict[str, dict[str, Any]]:
        """Statistics per topic: type, messages published, subscribers, drops."""
        return {
            name: {
                "type": t.type.__name__,
                "published": t.published,
                "subscribers": len(t.subscriptions) + len(t.listeners),
                "dropped": sum(s.dropped for s in t.subscriptions),
            }
            for name, t in self._topics.items()
        }

    def close(self) -> None:
        """End every subscription (their ``async for`` loops finish)."""
        self._closed = True
        for topic in self._topics.values():
            for sub in list(topic.subscriptions):
                sub.close()
