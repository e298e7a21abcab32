"""OpenClonk's group files (``.ocd``, ``.ocg``, ``.ocf``): a gzip stream with a changed magic
holding a scrambled header, a table of entries and their contents; an entry may be a group in
turn (not compressed again). Written by hand: no maintained library reads the format (OpenClonk's
own ``c4group`` tool is not packaged in Debian).

Layout (little-endian): header of 204 bytes (scrambled: every byte XOR 237, then the first and
third byte of each 3-byte triple swapped), its entry count at 0x24; then one 316-byte core per
entry (name, 260 bytes NUL-padded; is-a-group flag at 264; size at 268; offset at 276, counted
from the end of the table); then the contents.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator

from ...errors import InputError

MAGIC = b"\x1e\x8c"
HEADER_ID = b"RedWolf Design GrpFolder"
HEADER_SIZE = 204
CORE_SIZE = 316


def _unscramble(head: bytes) -> bytes:
    b = bytearray(x ^ 237 for x in head)
    for i in range(0, len(b) - 2, 3):
        b[i], b[i + 2] = b[i + 2], b[i]
    return bytes(b)


def _scramble(head: bytes) -> bytes:
    b = bytearray(head)
    for i in range(0, len(b) - 2, 3):
        b[i], b[i + 2] = b[i + 2], b[i]
    return bytes(x ^ 237 for x in b)


def _entries(buf: bytes, where: str) -> list[tuple[str, bool, bytes]]:
    """(name, is a group, contents) of each entry of an uncompressed group."""
    if len(buf) < HEADER_SIZE:
        raise InputError(f"{where}: not an OpenClonk group (too short)")
    head = _unscramble(buf[:HEADER_SIZE])
    if not head.startswith(HEADER_ID):
        raise InputError(f"{where}: not an OpenClonk group (bad header)")
    count = struct.unpack_from("<i", head, 0x24)[0]
    base = HEADER_SIZE + CORE_SIZE * count
    if count < 0 or base > len(buf):
        raise InputError(f"{where}: corrupted group (entry table past the end)")
    out = []
    for i in range(count):
        core = HEADER_SIZE + CORE_SIZE * i
        name = buf[core:core + 260].split(b"\0", 1)[0].decode("latin-1")
        child, size, _, offset = struct.unpack_from("<iiii", buf, core + 264)
        start = base + offset
        if size < 0 or offset < 0 or start + size > len(buf) or not name or "/" in name or name in (".", ".."):
            raise InputError(f"{where}: corrupted group (entry {i} {name!r})")
        out.append((name, bool(child), buf[start:start + size]))
    return out


def read_group(data: bytes, where: str = "group") -> dict[str, bytes]:
    """Every file of a packed group and of the groups inside it: path (``A.ocd/B.ocd/Graphics.mesh``)
    -> contents. Raises InputError on anything that is not a well-formed group."""
    if data[:2] != MAGIC:
        raise InputError(f"{where}: not an OpenClonk group (no group magic)")
    try:
        buf = zlib.decompress(b"\x1f\x8b" + data[2:], wbits=31)
    except zlib.error as exc:
        raise InputError(f"{where}: corrupted group ({exc})") from None
    return dict(_walk(buf, "", where))


def _walk(buf: bytes, prefix: str, where: str) -> Iterator[tuple[str, bytes]]:
    for name, is_group, contents in _entries(buf, where + ("/" + prefix.rstrip("/") if prefix else "")):
        if is_group:
            yield from _walk(contents, prefix + name + "/", where)
        else:
            yield prefix + name, contents


def format_group(files: dict[str, bytes]) -> bytes:
    """A packed group holding ``files`` (path -> contents; a path's folders become groups): the
    inverse of :func:`read_group`, for tests and fixtures."""
    return MAGIC + zlib.compress(_format(files), wbits=31)[2:]


def _format(files: dict[str, bytes]) -> bytes:
    entries: dict[str, tuple[bool, bytes]] = {}
    groups: dict[str, dict[str, bytes]] = {}
    for path, contents in files.items():
        head, _, rest = path.partition("/")
        if rest:
            groups.setdefault(head, {})[rest] = contents
        else:
            entries[head] = (False, contents)
    for name, sub in groups.items():
        entries[name] = (True, _format(sub))
    head = bytearray(HEADER_SIZE)
    head[:len(HEADER_ID)] = HEADER_ID
    struct.pack_into("<iii", head, 0x1C, 1, 2, len(entries))
    cores, blobs, offset = [], [], 0
    for name, (is_group, contents) in entries.items():
        core = bytearray(CORE_SIZE)
        core[:len(name)] = name.encode("latin-1")
        struct.pack_into("<iiiii", core, 260, 1, int(is_group), len(contents), 0, offset)
        cores.append(bytes(core))
        blobs.append(contents)
        offset += len(contents)
    return _scramble(bytes(head)) + b"".join(cores) + b"".join(blobs)
