"""Reading and writing images: the size read from the header and checked before any pixel is decoded.

A map image is small on disk and large in memory: a 439 KB PNG of 20000 x
20000 pixels decodes to 400 MB, and every table the planner and the
simulator build over it multiplies that. So the header is read first -
PNG, PNM (PGM/PPM/PBM/PAM), BMP, JPEG, TIFF and WebP, the formats OpenCV
reads that a map is drawn in - and the caller's limit on pixels and on a
side is applied before OpenCV decodes anything. OpenCV's and its codecs'
own chatter (``[ WARN ]``, ``libpng warning``, ``Corrupt JPEG data``) is
kept off the terminal: the user sees one message, ours.
"""

from __future__ import annotations

import contextlib
import os
import struct
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .files import ConfigError, check_output_file, read_bytes

#: what a map or layer file may weigh on disk (the shipped 1500 x 1500 maps are under 100 KB)
MAX_IMAGE_BYTES = 64 * 1024 * 1024
FORMATS = "PNG, PGM/PPM/PBM, BMP, JPEG, TIFF or WebP"


@dataclass(frozen=True)
class ImageHeader:
    format: str
    width: int
    height: int


def _pnm(data: bytes) -> ImageHeader | None:
    if data[1:2] == b"7":  # PAM: WIDTH and HEIGHT lines
        fields = dict(line.split(None, 1) for line in data[3:1024].decode("ascii", "replace").splitlines()
                      if len(line.split(None, 1)) == 2)
        try:
            return ImageHeader("PAM", int(fields["WIDTH"]), int(fields["HEIGHT"]))
        except (KeyError, ValueError):
            return None
    numbers: list[int] = []
    token = b""
    k = 2
    while len(numbers) < 2 and k < min(len(data), 4096):
        ch = data[k:k + 1]
        if ch == b"#":
            end = data.find(b"\n", k)
            k = len(data) if end < 0 else end
        elif ch.isdigit():
            token += ch
        elif ch.isspace() and token:
            numbers.append(int(token))
            token = b""
        elif not ch.isspace():
            return None
        k += 1
    return ImageHeader("PNM", numbers[0], numbers[1]) if len(numbers) == 2 else None


def _jpeg(data: bytes) -> ImageHeader | None:
    k = 2
    while k + 4 <= len(data):
        if data[k] != 0xFF:
            return None
        marker = data[k + 1]
        if marker == 0xFF:  # fill byte
            k += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD9)):  # no length
            k += 2
            continue
        (length,) = struct.unpack_from(">H", data, k + 2)
        if marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF):
            if k + 9 > len(data):
                return None
            height, width = struct.unpack_from(">HH", data, k + 5)
            return ImageHeader("JPEG", width, height)
        if length < 2:
            return None
        k += 2 + length
    return None


def _tiff(data: bytes) -> ImageHeader | None:
    order = "<" if data[:2] == b"II" else ">"
    if len(data) < 8:
        return None
    (offset,) = struct.unpack_from(order + "I", data, 4)
    if offset + 2 > len(data):
        return None
    (count,) = struct.unpack_from(order + "H", data, offset)
    size: dict[int, int] = {}
    for k in range(count):
        at = offset + 2 + 12 * k
        if at + 12 > len(data):
            break
        tag, kind = struct.unpack_from(order + "HH", data, at)
        if tag in (256, 257):
            size[tag] = struct.unpack_from(order + ("H" if kind == 3 else "I"), data, at + 8)[0]
    return ImageHeader("TIFF", size[256], size[257]) if len(size) == 2 else None


def _webp(data: bytes) -> ImageHeader | None:
    chunk = data[12:16]
    if chunk == b"VP8 " and len(data) >= 30:
        width, height = struct.unpack_from("<HH", data, 26)
        return ImageHeader("WebP", width & 0x3FFF, height & 0x3FFF)
    if chunk == b"VP8L" and len(data) >= 25:
        (bits,) = struct.unpack_from("<I", data, 21)
        return ImageHeader("WebP", (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1)
    if chunk == b"VP8X" and len(data) >= 30:
        width = int.from_bytes(data[24:27], "little") + 1
        height = int.from_bytes(data[27:30], "little") + 1
        return ImageHeader("WebP", width, height)
    return None


def image_header(data: bytes) -> ImageHeader | None:
    """The format and size an image file's header declares; None when it is none of :data:`FORMATS`."""
    try:
        if data.startswith(b"\x89PNG\r\n\x1a\n") and data[12:16] == b"IHDR":
            width, height = struct.unpack_from(">II", data, 16)
            return ImageHeader("PNG", width, height)
        if data[:1] == b"P" and data[1:2] in b"1234567" and len(data) > 2 and data[2:3].isspace():
            return _pnm(data)
        if data.startswith(b"BM") and len(data) >= 26:
            (dib,) = struct.unpack_from("<I", data, 14)
            if dib == 12:
                width, height = struct.unpack_from("<HH", data, 18)
            else:
                width, height = struct.unpack_from("<ii", data, 18)
            return ImageHeader("BMP", abs(width), abs(height))
        if data.startswith(b"\xff\xd8"):
            return _jpeg(data)
        if data[:4] in (b"II*\x00", b"MM\x00*"):
            return _tiff(data)
        if data.startswith(b"RIFF") and data[8:12] == b"WEBP":
            return _webp(data)
    except (struct.error, ValueError, IndexError):
        return None
    return None


@contextlib.contextmanager
def quiet_codecs() -> Iterator[None]:
    """OpenCV's log and its codecs' stderr lines silenced for the ``with`` block (this thread's work)."""
    import cv2

    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        saved = os.dup(2)
    except OSError:  # no stderr to silence
        saved = None
    try:
        if saved is not None:
            sys.stderr.flush()
            with tempfile.TemporaryFile() as sink:
                os.dup2(sink.fileno(), 2)
                try:
                    yield
                finally:
                    os.dup2(saved, 2)
        else:
            yield
    finally:
        if saved is not None:
            os.close(saved)
        cv2.utils.logging.setLogLevel(level)


def read_image_file(path: str | os.PathLike[str], what: str, *, max_side: int, max_pixels: int,
                    why: str) -> tuple[bytes, ImageHeader]:
    """The bytes of the image file ``path`` and its header, not decoded.

    Refused with a :class:`ConfigError`: a file that is not a regular file,
    not one of :data:`FORMATS`, or whose header declares more than
    ``max_side`` pixels on a side or ``max_pixels`` in all - ``why`` says
    why that is the limit.
    """
    data = read_bytes(path, what, MAX_IMAGE_BYTES)
    header = image_header(data)
    check_image_size(header, path, what, max_side=max_side, max_pixels=max_pixels, why=why)
    assert header is not None
    return data, header


def check_image_size(header: ImageHeader | None, path: str | os.PathLike[str], what: str, *, max_side: int,
                     max_pixels: int, why: str) -> None:
    """Refuse (a :class:`ConfigError`) an image that is none of :data:`FORMATS`, or larger than the limits."""
    if header is None:
        raise ConfigError(path, f"{what} cannot be read as an image (it is none of {FORMATS})")
    w, h = header.width, header.height
    if w < 1 or h < 1:
        raise ConfigError(path, f"{what} declares {w} x {h} pixels: an image has at least one")
    if w > max_side or h > max_side or w * h > max_pixels:
        raise ConfigError(path, f"{what} is {w} x {h} pixels ({header.format}); the limit is {max_side} pixels "
                                f"on a side and {max_pixels / 1e6:g} million in all: {why}")


def decode_image(data: bytes, header: ImageHeader, path: str | os.PathLike[str], what: str,
                 colour: bool | None = None) -> Any:
    """OpenCV's array of an image :func:`read_image_file` read (``colour`` None: as stored, True: BGR,
    False: grey); a damaged one is a :class:`ConfigError`."""
    import cv2
    import numpy as np

    flags = cv2.IMREAD_UNCHANGED if colour is None else (cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE)
    with quiet_codecs():
        try:
            image = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
        except cv2.error as exc:
            reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else "OpenCV failed"
            raise ConfigError(path, f"{what} cannot be decoded ({header.format}): {reason}") from None
    if image is None or image.size == 0:
        raise ConfigError(path, f"{what} cannot be decoded: the {header.format} data is damaged or cut short")
    h, w = header.height, header.width
    if image.shape[:2] not in ((h, w), (w, h)):  # (w, h): a JPEG turned by its EXIF orientation
        raise ConfigError(path, f"{what} decodes to {image.shape[1]} x {image.shape[0]} pixels, not the {w} x {h} "
                                "its header declares")
    return image


def read_image(path: str | os.PathLike[str], what: str, *, colour: bool | None = None, max_side: int,
               max_pixels: int, why: str) -> Any:
    """Read and decode the image file ``path``: :func:`read_image_file` then :func:`decode_image`."""
    data, header = read_image_file(path, what, max_side=max_side, max_pixels=max_pixels, why=why)
    return decode_image(data, header, path, what, colour)


def check_image_output(path: str | os.PathLike[str], option: str) -> None:
    """Refuse, before any work, a picture's path that cannot take a file or whose suffix OpenCV cannot write
    (raises :class:`ConfigError`)."""
    import cv2

    check_output_file(path, option)
    if not cv2.haveImageWriter(os.fspath(path)):
        raise ConfigError(f"{option} {os.fspath(path)}", "OpenCV writes no image with this suffix: end the name "
                                                         "in .png (or .jpg, .bmp, .tiff)")


def write_image(path: str | Path, image: Any) -> None:
    """Write an image (OpenCV's BGR array; the format from the suffix); a failure is a :class:`ConfigError`."""
    import cv2

    with quiet_codecs():
        try:
            written = cv2.imwrite(str(path), image)
        except cv2.error as exc:
            written, reason = False, str(exc).strip().splitlines()[-1]
        else:
            reason = "unknown image format or folder does not exist"
    if not written:
        raise ConfigError(path, f"cannot write the image: {reason}")
