"""NMEA 0183 from a GPS receiver: bytes in, GGA and RMC sentences out.

A pure parser, free of I/O: :meth:`NmeaParser.feed` takes the bytes as the
port delivers them, in any chunking, and returns what each sentence that
ended in them said. The serial module (:mod:`.gps`) does the rest.

Framing: ``$`` address ``,`` fields ``*HH`` CR LF, ``HH`` the XOR of the
characters between ``$`` and ``*`` in hexadecimal (a lone LF ends a line
too). NMEA 0183 allows 82 characters, but receivers send more - the MT3339
of the Adafruit Ultimate GPS an 84-character GGA, u-blox F9P high-precision
output, SkyTraq and BT-Q818 longer still - and pynmea2, gpsd and ROS's
nmea_navsat_driver read them: so does this parser, up to
:data:`MAX_LENGTH` (a bound for a line whose end was lost, not a rule of
NMEA), and counts them (``long_sentences``). The talkers of a GNSS receiver
(``GP`` GPS, ``GN`` several systems, ``GL`` GLONASS, ``GA`` Galileo,
``GB``/``BD`` BeiDou) and of an integrated (INS) receiver (``IN``, as
nmea_navsat_driver reads it) are read; GGA (the fix: position, quality,
satellites, HDOP, altitude) and RMC (status A/V, mode, speed and course) are
parsed, every other well-formed sentence is counted by its address and
ignored.

What a receiver says about an epoch without a fix is taken as it means it:
an empty GGA quality or RMC status is "no fix", and the position of a no-fix
epoch is not read at all (the MediaTek MT3329 fills it with ``8960.0000`` and
others with ``36000.0000``: placeholders, not field errors). A GGA that
counts 0 satellites and an RMC whose mode (NMEA 2.3) is N are no fix either
(:class:`Gga` / :class:`Rmc` say so; the GPS module publishes them as such).

A receiver's stream is input, not an invariant: bytes are lost, lines run
together, a cable picks up noise. So nothing raises. Bytes outside a
sentence are counted and skipped (a doubled ``$``, as some loggers write it,
is one of them); a sentence cut short by the next ``$``, a line over
:data:`MAX_LENGTH`, a wrong checksum or a field that does not parse is a
:class:`Rejected` whose reason says what and where (``"GGA field 6 (fix
quality) 'x' is not a number"``, ``"checksum 4A, sentence says 4B"``),
counted by kind, and the parser is back in step at the next ``$``.
"""

from __future__ import annotations

import enum
import re
from dataclasses import asdict, dataclass

#: the longest sentence NMEA 0183 allows, ``$`` to LF; longer ones are read (and counted)
NMEA_LENGTH = 82
#: the longest line read, ``$`` to LF: three times NMEA's, room for every receiver's output (the longest
#: in gpsd's regression logs is a 203-character proprietary $PGLOR); a bound for a line whose end was lost
MAX_LENGTH = 256
#: the talker identifiers of GNSS receivers, and IN of an integrated (GNSS + inertial) one
TALKERS = frozenset({"GP", "GN", "GL", "GA", "GB", "BD", "IN"})
#: RMC's mode (NMEA 2.3 field 12) that says the data are not valid whatever the status says
RMC_MODE_NOT_VALID = "N"
#: speed over ground beyond this, knots (~1,850 km/h), is not a ground vehicle's or a receiver's reading
MAX_SPEED_KNOTS = 1000.0
#: metres per second in a knot
KNOT = 1852.0 / 3600.0
#: sentence addresses counted one by one in ``NmeaParser.ignored``; beyond, as "other"
MAX_IGNORED_ADDRESSES = 32

_DOLLAR, _CR, _LF = ord("$"), ord("\r"), ord("\n")
_HEX = frozenset(b"0123456789ABCDEFabcdef")
_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)")
_INTEGER = re.compile(r"\d+")
_TIME = re.compile(r"(\d\d)(\d\d)(\d\d(?:\.\d*)?)")
_ANGLE = re.compile(r"(\d{1,3})(\d\d(?:\.\d*)?)")
_ADDRESS = re.compile(r"[A-Z]{5}")


class RejectKind(enum.Enum):
    """Why a sentence was refused."""

    FRAMING = "framing"  # cut short, not printable, no '*HH' checksum
    TOO_LONG = "too_long"  # over MAX_LENGTH characters without a line end (lost, or not NMEA)
    CHECKSUM = "checksum"  # framed, but the checksum does not match
    FIELD = "field"  # checksum right, a field wrong (a receiver bug, or a checksum collision)


@dataclass(frozen=True, slots=True)
class Gga:
    """A GGA sentence: the fix of one epoch - where, how well, from how many satellites.

    Angles are decimal degrees (north and east positive). ``quality`` is the
    receiver's fix quality: 0 none, 1 GPS, 2 differential (SBAS on most
    hobby receivers), 3 PPS, 4 RTK fixed, 5 RTK float, 6 estimated (dead
    reckoning), 7 manual, 8 simulation; an empty quality is read as 0.
    ``utc`` is seconds since midnight UTC. Empty fields are None, and so is
    the position of an epoch of quality 0 (receivers put placeholders there).
    """

    talker: str
    utc: float | None
    latitude: float | None
    longitude: float | None
    quality: int
    satellites: int | None
    hdop: float | None
    #: antenna height above mean sea level, m
    altitude: float | None
    #: height of the WGS84 ellipsoid above mean sea level (geoid separation), m
    geoid_separation: float | None

    @property
    def no_satellites(self) -> bool:
        """The receiver counts 0 satellites in use: whatever its quality says, nothing was measured."""
        return self.satellites == 0


@dataclass(frozen=True, slots=True)
class Rmc:
    """An RMC sentence: the receiver's verdict on the epoch (status A or V, and mode), speed and course.

    The position, speed and course of an epoch that is not valid are None
    (receivers put placeholders there).
    """

    talker: str
    utc: float | None
    #: status A and a mode (if any) other than N; V, an empty status or mode N is the receiver's own word
    #: that the data are not valid
    valid: bool
    latitude: float | None
    longitude: float | None
    #: speed over ground, m/s
    speed: float | None
    #: course over ground, degrees clockwise from true north
    course: float | None
    #: NMEA 2.3's mode indicator (A autonomous, D differential, E estimated, M manual, S simulator, N not valid,
    #: and more in 4.x), None for a receiver older than 2.3
    mode: str | None = None


@dataclass(frozen=True, slots=True)
class Rejected:
    """A sentence refused, with why and where."""

    kind: RejectKind
    reason: str
    #: the sentence as received (bytes that are not printable shown as \\xNN)
    text: str
    #: the stream offset of its ``$`` (bytes fed since the parser was made)
    offset: int

    def __str__(self) -> str:
        return f"{self.reason}: {self.text}"


Sentence = Gga | Rmc


@dataclass
class NmeaCounters:
    """What the parser has seen since it was made."""

    bytes: int = 0
    #: sentences whose framing and checksum were right
    sentences: int = 0
    gga: int = 0
    rmc: int = 0
    #: right sentences of other types or talkers (see ``NmeaParser.ignored``)
    ignored: int = 0
    framing_errors: int = 0
    too_long: int = 0
    checksum_errors: int = 0
    field_errors: int = 0
    #: right sentences longer than NMEA's 82 characters (read like the others)
    long_sentences: int = 0
    #: bytes outside any sentence, skipped while looking for the next ``$`` (a doubled ``$`` among them)
    garbage_bytes: int = 0

    @property
    def rejected(self) -> int:
        return self.framing_errors + self.too_long + self.checksum_errors + self.field_errors

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


_COUNTER = {RejectKind.FRAMING: "framing_errors", RejectKind.TOO_LONG: "too_long",
            RejectKind.CHECKSUM: "checksum_errors", RejectKind.FIELD: "field_errors"}


class _FieldError(ValueError):
    """A field that does not parse (caught in the parser: it never leaves it)."""


def _printable(line: bytes | bytearray) -> str:
    return "".join(chr(b) if 0x20 <= b < 0x7F else f"\\x{b:02x}" for b in line)


class NmeaParser:
    """Bytes in, sentences out; keeps its place across ``feed`` calls."""

    def __init__(self, max_length: int = MAX_LENGTH) -> None:
        self.max_length = max_length
        self.counters = NmeaCounters()
        #: right sentences that were not parsed, by address (``GPGSV``, ``PUBX`` ...)
        self.ignored: dict[str, int] = {}
        self._line: bytearray | None = None  # the sentence being received, from its '$'
        self._start = 0  # the stream offset of its '$'

    def restart(self) -> None:
        """A new stream (the port reopened): forget the partial sentence, keep the counters."""
        self._line = None

    def feed(self, data: bytes) -> list[Gga | Rmc | Rejected]:
        """Every GGA and RMC, and every sentence refused, that ends in ``data``."""
        out: list[Gga | Rmc | Rejected] = []
        offset = self.counters.bytes
        self.counters.bytes += len(data)
        for k, b in enumerate(data):
            line = self._line
            if b == _DOLLAR:
                if line is not None and len(line) == 1:  # '$$': a logger's doubled '$', not a lost sentence
                    self.counters.garbage_bytes += 1
                elif line is not None:
                    out.append(self._reject(RejectKind.FRAMING, f"sentence cut short after {len(line)} characters "
                                                                "by the next '$' (bytes lost on the line?)", line))
                self._line, self._start = bytearray(b"$"), offset + k
            elif line is None:
                if b != _CR and b != _LF:
                    self.counters.garbage_bytes += 1
            elif b == _LF:
                self._line = None
                sentence = self._sentence(line)
                if sentence is not None:
                    out.append(sentence)
            else:
                line.append(b)
                if len(line) >= self.max_length:  # with its LF still to come: too long
                    self._line = None  # the rest of the line is garbage up to the next '$'
                    out.append(self._reject(RejectKind.TOO_LONG, f"longer than {self.max_length} characters "
                                                                 "without a line end", line))
        return out

    def _reject(self, kind: RejectKind, reason: str, line: bytes | bytearray) -> Rejected:
        name = _COUNTER[kind]
        setattr(self.counters, name, getattr(self.counters, name) + 1)
        return Rejected(kind, reason, _printable(line), self._start)

    def _sentence(self, line: bytearray) -> Gga | Rmc | Rejected | None:
        """The sentence ``line`` holds ('$' to the checksum), or None for one that is right but ignored."""
        while line.endswith(b"\r"):  # CR LF, or CR CR LF from a logger that adds its own
            del line[-1]
        for k, b in enumerate(line):
            if not 0x20 <= b < 0x7F:
                return self._reject(RejectKind.FRAMING, f"character {b:#04x} at position {k} is not printable", line)
        star = line.rfind(b"*")
        if star < 0:
            return self._reject(RejectKind.FRAMING, "no '*HH' checksum at the end", line)
        given = line[star + 1:]
        if len(given) != 2 or not set(given) <= _HEX:
            return self._reject(RejectKind.FRAMING, f"checksum '*{given.decode()}' is not '*' and two hex digits",
                                line)
        computed = 0
        for b in line[1:star]:
            computed ^= b
        if computed != int(given, 16):
            return self._reject(RejectKind.CHECKSUM, f"checksum {computed:02X}, sentence says {given.decode().upper()}",
                                line)
        self.counters.sentences += 1
        if len(line) + 2 > NMEA_LENGTH:  # with its CR LF
            self.counters.long_sentences += 1
        fields = line[1:star].decode("ascii").split(",")
        address = fields[0]
        try:
            if address.startswith("P"):  # proprietary: $PUBX, $PMTK ...
                parsed = None
            elif not _ADDRESS.fullmatch(address):
                raise _FieldError(f"field 0 (address) '{address}' is not a talker and a sentence type (as GPGGA)")
            elif address[:2] in TALKERS and address[2:] == "GGA":
                parsed = _gga(address[:2], _Fields("GGA", fields))
            elif address[:2] in TALKERS and address[2:] == "RMC":
                parsed = _rmc(address[:2], _Fields("RMC", fields))
            else:
                parsed = None
        except _FieldError as exc:
            return self._reject(RejectKind.FIELD, str(exc), line)
        if parsed is None:
            self.counters.ignored += 1
            key = address if address in self.ignored or len(self.ignored) < MAX_IGNORED_ADDRESSES else "other"
            self.ignored[key] = self.ignored.get(key, 0) + 1
        elif isinstance(parsed, Gga):
            self.counters.gga += 1
        else:
            self.counters.rmc += 1
        return parsed


# Fields -----------------------------------------------------------------------


class _Fields:
    """A sentence's fields, read by number (0 = the address) with a message naming the field.

    Fields beyond the last one sent read as empty: receivers drop trailing
    fields they do not fill (the Saab R4 sends a GGA of 13 fields).
    """

    def __init__(self, kind: str, fields: list[str]) -> None:
        self.kind = kind
        self.fields = fields

    def __getitem__(self, k: int) -> str:
        return self.fields[k] if k < len(self.fields) else ""

    def require(self, count: int) -> None:
        if len(self.fields) - 1 < count:
            n = len(self.fields) - 1
            raise _FieldError(f"{self.kind} has {n} field{'' if n == 1 else 's'} after the address, needs {count}")

    def _where(self, k: int, name: str) -> str:
        return f"{self.kind} field {k} ({name})"

    def fail(self, k: int, name: str, problem: str) -> _FieldError:
        return _FieldError(f"{self._where(k, name)} '{self[k]}' {problem}")

    def empty(self, k: int, name: str, because: str) -> _FieldError:
        return _FieldError(f"{self._where(k, name)} is empty {because}")

    def decimal(self, k: int, name: str) -> float | None:
        text = self[k]
        if not text:
            return None
        if not _DECIMAL.fullmatch(text):
            raise self.fail(k, name, "is not a number")
        return float(text)

    def bounded(self, k: int, name: str, low: float, high: float, unit: str) -> float | None:
        """A decimal within ``[low, high]``: a reading outside is a damaged field, not a measurement."""
        value = self.decimal(k, name)
        if value is not None and not low <= value <= high:
            raise self.fail(k, name, f"is outside {low:g} to {high:g} {unit}")
        return value

    def integer(self, k: int, name: str) -> int | None:
        text = self[k]
        if not text:
            return None
        if not _INTEGER.fullmatch(text):
            raise self.fail(k, name, "is not a whole number" if _DECIMAL.fullmatch(text) else "is not a number")
        return int(text)

    def time(self, k: int) -> float | None:
        text = self[k]
        if not text:
            return None
        m = _TIME.fullmatch(text)
        if not m:
            raise self.fail(k, "UTC time", "is not a time hhmmss.ss")
        hours, minutes, seconds = int(m[1]), int(m[2]), float(m[3])
        if hours > 23 or minutes > 59 or seconds >= 61.0:  # 60.x: a leap second
            raise self.fail(k, "UTC time", "is not a time of day")
        return hours * 3600.0 + minutes * 60.0 + seconds

    def angle(self, k: int, name: str, limit: int, hemispheres: str) -> float | None:
        """ddmm.mmmm (latitude) or dddmm.mmmm (longitude) in field ``k``, its hemisphere in ``k + 1``."""
        text, hemisphere = self[k], self[k + 1]
        if not text:
            return None
        m = _ANGLE.fullmatch(text)
        if not m:
            raise self.fail(k, name, f"is not {'d' * len(str(limit))}mm.mmmm")
        degrees, minutes = int(m[1]), float(m[2])
        if minutes >= 60.0 or degrees + minutes / 60.0 > limit:
            raise self.fail(k, name, f"is beyond {limit} degrees (or its minutes beyond 59)")
        if not hemisphere:
            raise self.empty(k + 1, f"{hemispheres[0]}/{hemispheres[1]}", f"but field {k} ({name}) is not")
        if hemisphere not in hemispheres:
            raise self.fail(k + 1, f"{hemispheres[0]}/{hemispheres[1]}", f"is not {hemispheres[0]} or {hemispheres[1]}")
        value = degrees + minutes / 60.0
        return -value if hemisphere == hemispheres[1] else value

    def position(self, k: int, fixed: bool, because: str) -> tuple[float | None, float | None]:
        """Latitude (fields ``k``, ``k + 1``) and longitude (``k + 2``, ``k + 3``); None for an epoch without a fix.

        A fix must have both; the position of an epoch without a fix is not
        read: receivers fill it with placeholders (``8960.0000,N``).
        """
        if not fixed:
            return None, None
        latitude = self.angle(k, "latitude", 90, "NS")
        longitude = self.angle(k + 2, "longitude", 180, "EW")
        if latitude is None or longitude is None:
            j, name = (k, "latitude") if latitude is None else (k + 2, "longitude")
            raise self.empty(j, name, f"but {because}")
        return latitude, longitude


def _gga(talker: str, f: _Fields) -> Gga:
    # 1 time, 2-3 latitude, 4-5 longitude, 6 quality, 7 satellites, 8 HDOP,
    # 9-10 altitude (M), 11-12 geoid separation (M), 13 age of corrections, 14 station;
    # 10 on are left out by some receivers
    f.require(9)
    quality = f.integer(6, "fix quality") or 0  # empty: the receiver has no fix to qualify
    latitude, longitude = f.position(2, quality > 0, f"field 6 (fix quality) is {quality}")
    hdop = f.decimal(8, "HDOP")
    if hdop is not None and hdop < 0:
        raise f.fail(8, "HDOP", "is negative")
    return Gga(talker=talker, utc=f.time(1), latitude=latitude, longitude=longitude, quality=quality,
               satellites=f.integer(7, "satellites"), hdop=hdop, altitude=f.decimal(9, "altitude"),
               geoid_separation=f.decimal(11, "geoid separation"))


def _rmc(talker: str, f: _Fields) -> Rmc:
    # 1 time, 2 status, 3-4 latitude, 5-6 longitude, 7 speed (knots), 8 course,
    # 9 date, 10-11 magnetic variation, (NMEA 2.3) 12 mode, (4.1) 13 navigational status
    f.require(9)
    status, mode = f[2], f[12] or None
    if status not in ("A", "V", ""):
        raise f.fail(2, "status", "is not A or V")
    valid = status == "A" and mode != RMC_MODE_NOT_VALID
    because = "field 2 (status) is A" if mode is None else f"field 2 (status) is A and field 12 (mode) is {mode}"
    latitude, longitude = f.position(3, valid, because)
    speed = course = None
    if valid:
        speed = f.bounded(7, "speed", 0.0, MAX_SPEED_KNOTS, "knots")
        course = f.bounded(8, "course", 0.0, 360.0, "degrees")
    return Rmc(talker=talker, utc=f.time(1), valid=valid, latitude=latitude, longitude=longitude,
               speed=None if speed is None else speed * KNOT, course=course, mode=mode)
