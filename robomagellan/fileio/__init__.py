"""The user's files, read safely: one place for every reader's rules.

- :mod:`.files`: regular files only, bounded sizes, one-line errors
  (:class:`ConfigError`), output paths checked before a run, whole writes;
- :mod:`.yaml_reader` and :mod:`.json_reader`: the one YAML and the one
  JSON reader (bounded aliases, depth and numbers; a duplicate key is an
  error naming both lines); :mod:`.json_writer`: strict JSON (no NaN),
  written whole;
- :mod:`.documents`: the parsed :class:`Document` with the line of every
  key and its typed getters;
- :mod:`.images`: images' sizes read from the header and limited before
  decoding.
"""

from .documents import Document, YamlDoc, shown
from .files import (
    MAX_TEXT_BYTES,
    ConfigError,
    check_output_file,
    check_regular_file,
    printable,
    read_bytes,
    read_text,
    write_text_whole,
    write_whole,
)
from .images import (
    MAX_IMAGE_BYTES,
    ImageHeader,
    check_image_output,
    check_image_size,
    decode_image,
    image_header,
    quiet_codecs,
    read_image,
    read_image_file,
    write_image,
)
from .json_reader import parse_json, read_json
from .json_writer import to_json, write_json
from .yaml_reader import MAX_DEPTH, MAX_INTEGER_DIGITS, MAX_NODES, parse_yaml, read_yaml

__all__ = [
    "MAX_DEPTH", "MAX_IMAGE_BYTES", "MAX_INTEGER_DIGITS", "MAX_NODES", "MAX_TEXT_BYTES", "ConfigError", "Document", "ImageHeader",
    "YamlDoc", "check_image_output", "check_image_size", "check_output_file", "decode_image", "check_regular_file", "image_header", "parse_json", "parse_yaml", "printable",
    "quiet_codecs", "read_bytes", "read_image", "read_image_file", "read_json", "read_text", "read_yaml", "shown", "write_image",
    "to_json", "write_json", "write_text_whole", "write_whole",
]
