"""Unpacking zip archives (SSP systems, FMUs) safely: every limit is checked before a byte
is written, and again while writing.

Every archive the package unpacks goes through `extract`: an ``.ssp`` in
`cosim.engine.ssp.open_system`, each ``.fmu`` that `cosim.engine.execution.Execution` loads. `check_archive`
does the same checks from the zip directory alone (nothing written; `cosim.engine.ssp`
checks every FMU of a system with it before reading its model description). A refusal is
an `ArchiveError` (a ``ValueError``) that names the file, the entry, the figure and the
limit, and says how to raise the limit.

Limits (environment variables, read at each call)
-------------------------------------------------
``MRSC_MAX_UNPACKED_BYTES`` (default 4 GiB, `DEFAULT_MAX_UNPACKED_BYTES`)
    The most one archive may unpack to, the sum of its entries' sizes. Our own FMUs
    unpack to 0.1-2.5 MB and ``FullVehicle.ssp`` to 2.2 MB; a measured road played back
    by an FMU is its CSV table, 100 MB for about 25 hours of four tracks at 100 Hz, 700 MB
    for 4 hours at 1 kHz. 4 GiB stays above all of that and still stops an archive from
    filling a temporary folder. Sizes take a suffix: ``8G``, ``500M``, ``8GiB``, or bytes.
``MRSC_MAX_COMPRESSION_RATIO`` (default 200, `DEFAULT_MAX_COMPRESSION_RATIO`)
    The largest unpacked-to-packed ratio of an entry that unpacks to more than 1 MiB
    (`LARGE_ENTRY_BYTES`), and of the archive as a whole once it unpacks to more than
    that; and the entries compressed above it, whatever their size, may unpack to 1 MiB
    together (a limit on their total: a bomb of many entries of 1 MiB or less, padded
    with incompressible data to keep the whole archive under the ratio, is refused), so
    an archive unpacks to at most the ratio times its own size, plus 1 MiB. The
    entries of our FMUs and SSPs compress by 1 to 16 (binaries 1-3, C sources 4, XML 7-16,
    a noisy road CSV 2.4); zeros compress by about 1030 with deflate, and a CSV of rows
    of zeros by about 400, so 200 leaves a margin of 12 over the most compressible
    file we ship and refuses the zip bomb made of zeros (an SSP of 0.9 MB holding 200 MB
    of zeros). A small entry alone is not held to it (a 100 kB file of padding harms no
    one); the total of such entries and the ratio of the whole archive cover many.

Beyond the limits, free space: an archive that would not fit in the free space of the
folder it is unpacked into is refused before anything is written (an ``OSError`` with
``ENOSPC``).

Refused entries
---------------
Absolute names (``/etc/passwd``), drive letters (``C:...``), ``..`` components,
backslashes (a path separator on Windows), symbolic links and other entries that are
neither files nor folders, encrypted entries, unknown compression methods, names that
appear twice. Python's own ``extractall`` would quietly rewrite some of these; an FMU or
SSP that has them was not made by a tool that follows the standards, and is refused.

Truncated archives
------------------
A zip archive ends with its directory. A copy that was cut short has none at its end, but
the end of an FMU stored inside an SSP still looks like one, and Python's ``zipfile``
then reads the FMU's file list as the SSP's. So the end-of-archive record must end the
file and the directory must end where the record begins; otherwise the archive is
reported as truncated or corrupt.

What an FMU archive holds
-------------------------
`binary_platforms` reads the platforms of an FMU's ``binaries/`` from its entries (FMI
2.0.4 §2.3), `container_components` the components of an fmpy container FMU
(``resources/container.json``), and `missing_platforms` the platforms a container declares
that one of its components has no binary for: what ``mr-cosim export-system`` leaves out
and ``mr-cosim validate`` reports ("container platforms").
"""
from __future__ import annotations

import errno
import os
import re
import shutil
import stat
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from cosim.errors import ArchiveError, CorruptArchiveError, UsageError

__all__ = ["Limits", "current_limits", "read_size",
           "check_archive", "extract",
           "DEFAULT_MAX_UNPACKED_BYTES", "DEFAULT_MAX_COMPRESSION_RATIO", "LARGE_ENTRY_BYTES",
           "ENV_MAX_UNPACKED_BYTES", "ENV_MAX_COMPRESSION_RATIO", "format_bytes",
           "CONTAINER_CONFIG", "LIBRARY_EXTENSIONS", "FMI3_PLATFORMS", "binary_platforms",
           "container_components", "missing_platforms"]

ENV_MAX_UNPACKED_BYTES = "MRSC_MAX_UNPACKED_BYTES"
ENV_MAX_COMPRESSION_RATIO = "MRSC_MAX_COMPRESSION_RATIO"
DEFAULT_MAX_UNPACKED_BYTES = 4 * 1024 ** 3
DEFAULT_MAX_COMPRESSION_RATIO = 200.0
#: Entries (and archives) that unpack to more than this are held to the ratio limit.
LARGE_ENTRY_BYTES = 1024 ** 2
_CHUNK = 1024 ** 2
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate",
            zipfile.ZIP_BZIP2: "bzip2", zipfile.ZIP_LZMA: "lzma"}
_EOCD = b"PK\x05\x06"
_EOCD64 = b"PK\x06\x06"
_LOCATOR64 = b"PK\x06\x07"
_LOCAL = b"PK\x03\x04"


@dataclass(frozen=True)
class Limits:
    """What one archive may unpack to (see the module docstring)."""

    max_unpacked_bytes: int = DEFAULT_MAX_UNPACKED_BYTES
    max_compression_ratio: float = DEFAULT_MAX_COMPRESSION_RATIO


_UNITS = {"": 1, "b": 1, "k": 1024, "kb": 1000, "kib": 1024, "m": 1024 ** 2, "mb": 1000 ** 2,
          "mib": 1024 ** 2, "g": 1024 ** 3, "gb": 1000 ** 3, "gib": 1024 ** 3,
          "t": 1024 ** 4, "tb": 1000 ** 4, "tib": 1024 ** 4}
_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?(?:[eE][+]?\d+)?)\s*([A-Za-z]*)\s*$")


def read_size(name: str, default: int) -> int:
    """A size in bytes from the environment variable ``name`` (``8G``, ``500M``, ``8GiB``,
    ``4000000000``; K, M, G, T are powers of 1024, KB, MB, GB, TB of 1000), or ``default``
    when it is unset or empty; ``ValueError`` naming the variable and the value otherwise."""
    text = os.environ.get(name, "").strip()
    if not text:
        return int(default)
    match = _SIZE.match(text)
    unit = match.group(2).lower() if match else ""
    value = float(match.group(1)) * _UNITS[unit] if match and unit in _UNITS else 0.0
    if not 1 <= value < float("inf"):
        raise UsageError(f"the environment variable {name} must be a size in bytes > 0 "
                         f"(such as 8G, 500M or 4000000000) but was {text!r}")
    return int(value)


def _read_ratio(name: str, default: float) -> float:
    text = os.environ.get(name, "").strip()
    if not text:
        return float(default)
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value >= 1 and value != float("inf")):
        raise UsageError(f"the environment variable {name} must be a finite number >= 1 "
                         f"(such as 500) but was {text!r}")
    return value


def current_limits() -> Limits:
    """The limits in force: the environment variables, or the defaults."""
    return Limits(read_size(ENV_MAX_UNPACKED_BYTES, DEFAULT_MAX_UNPACKED_BYTES),
                  _read_ratio(ENV_MAX_COMPRESSION_RATIO, DEFAULT_MAX_COMPRESSION_RATIO))


def format_bytes(n: float) -> str:
    """``209715200`` -> ``"209,715,200 bytes (200 MiB)"``."""
    n = int(n)
    for unit, size in (("TiB", 1024 ** 4), ("GiB", 1024 ** 3), ("MiB", 1024 ** 2),
                       ("KiB", 1024)):
        if n >= size:
            return f"{n:,} bytes ({n / size:.3g} {unit})"
    return f"{n:,} bytes"


def _kind_hint(kind: str) -> str:
    return {"FMU": " (an FMU is a zip archive with modelDescription.xml at its root)",
            "SSP": " (an .ssp file is a zip archive with SystemStructure.ssd at its root)"
            }.get(kind, "")


# ----------------------------------------------------------------------------- the directory

def _end_of_archive(path: Path, label: str, kind: str) -> None:
    """The end-of-archive record must end the file, and the directory must end where it
    begins (module docstring: truncated archives)."""
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            head = fh.read(4)
            tail_len = min(size, 22 + 0xFFFF)
            fh.seek(size - tail_len)
            tail = fh.read(tail_len)
            record = None
            pos = tail.rfind(_EOCD)
            while pos >= 0:
                if pos + 22 <= len(tail):
                    (comment,) = struct.unpack("<H", tail[pos + 20:pos + 22])
                    if pos + 22 + comment == len(tail):
                        record = (size - tail_len + pos, tail[pos:pos + 22])
                        break
                pos = tail.rfind(_EOCD, 0, pos)
            if record is None:
                if size == 0:
                    raise CorruptArchiveError(label, "an empty file, not a zip archive"
                                              + _kind_hint(kind))
                if head == _LOCAL:
                    raise CorruptArchiveError(label, f"truncated or corrupt: it begins as a zip "
                                              f"archive but its {size:,} bytes end without the "
                                              "zip directory that closes an archive (a copy "
                                              "cut short?); copy or download it again")
                raise CorruptArchiveError(label, "not a zip archive" + _kind_hint(kind))
            where, eocd = record
            _, _, _, _, n_entries, cd_size, cd_offset, _ = struct.unpack("<4s4H2LH", eocd)
            directory_end = where
            if 0xFFFFFFFF in (cd_size, cd_offset) or n_entries == 0xFFFF:  # ZIP64
                if where < 20:
                    raise CorruptArchiveError(label, "corrupt: a ZIP64 archive without its ZIP64 "
                                              "end-of-directory locator")
                fh.seek(where - 20)
                locator = fh.read(20)
                if locator[:4] != _LOCATOR64:
                    raise CorruptArchiveError(label, "corrupt: a ZIP64 archive without its ZIP64 "
                                              "end-of-directory locator")
                (offset64,) = struct.unpack("<Q", locator[8:16])
                fh.seek(offset64)
                record64 = fh.read(56)
                if len(record64) < 56 or record64[:4] != _EOCD64:
                    raise CorruptArchiveError(label, "truncated or corrupt: its ZIP64 "
                                              "end-of-directory record is missing")
                cd_size, cd_offset = struct.unpack("<QQ", record64[40:56])
                directory_end = offset64
    except OSError as exc:
        raise OSError(exc.errno, f"cannot read {label}: {exc.strerror}", str(path)) from None
    start = directory_end - cd_size - cd_offset
    if start < 0:
        raise CorruptArchiveError(label, "corrupt: its zip directory claims more bytes than the "
                                  "file holds; copy or download it again")
    if start > 0:
        raise CorruptArchiveError(label, "truncated or corrupt: the zip directory at its end is "
                                  "not this file's own (it places the start of the archive "
                                  f"{start:,} bytes into the file: the directory of an archive "
                                  "stored inside it, left at the end of a copy cut short, or "
                                  "data in front of the archive); copy or download it again")


def _entry_problem(info: zipfile.ZipInfo) -> Optional[str]:
    name = info.filename
    if "\x00" in name:
        return "a NUL character in its name"
    if name.startswith("/"):
        return "an absolute name (entries must be relative to the archive's root)"
    if re.match(r"^[A-Za-z]:", name):
        return "a drive letter in its name (entries must be relative to the archive's root)"
    if "\\" in name:
        return "a backslash in its name (zip entries separate folders with '/'; on " \
               "Windows a backslash is a path separator)"
    if ".." in name.split("/"):
        return "a '..' component in its name (it would unpack outside its folder)"
    mode = info.external_attr >> 16
    if mode and stat.S_IFMT(mode) and not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        return "a symbolic link" if stat.S_ISLNK(mode) else \
            "neither a file nor a folder (a device, pipe or socket)"
    if info.flag_bits & 0x1:
        return "encrypted (a password is needed)"
    if info.compress_type not in _METHODS:
        return f"compressed with method {info.compress_type}, which cannot be unpacked " \
               "(stored, deflate, bzip2 and lzma can)"
    return None


def _raise_hint(env: str, example: str) -> str:
    return (f"if the file is trusted, raise the limit with the environment variable {env} "
            f"(for example {env}={example})")


def check_archive(path, label: Optional[str] = None, *, kind: str = "",
                  limits: Optional[Limits] = None) -> List[zipfile.ZipInfo]:
    """The entries of the zip archive ``path``, after every check that its directory allows:
    a whole archive (not truncated), entry names, kinds and methods, and the limits on
    unpacked size and compression ratio. Nothing is written.

    ``label`` names the file in messages (default: the path); ``kind`` ("FMU", "SSP") says
    what an archive of that kind holds when the file is not one.
    Raises `ArchiveError`; ``FileNotFoundError`` if there is no such file.
    """
    path = Path(path)
    label = str(label or path)
    lim = limits or current_limits()
    if not path.is_file():
        if not path.exists():
            raise FileNotFoundError(errno.ENOENT, f"{kind or 'archive'} not found", str(path))
        raise ArchiveError(label, "not a file" + _kind_hint(kind))
    _end_of_archive(path, label, kind)
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError,
            NotImplementedError) as exc:
        raise CorruptArchiveError(label, f"corrupt: its zip directory cannot be read "
                                         f"({exc})") from None
    seen = set()
    total = packed = 0
    for info in infos:
        problem = _entry_problem(info)
        if problem:
            raise ArchiveError(label, f"entry {info.filename!r} is refused: {problem}")
        key = info.filename.rstrip("/")
        if key in seen:
            raise ArchiveError(label, f"entry {info.filename!r} appears twice")
        seen.add(key)
        total += info.file_size
        packed += info.compress_size
        ratio = info.file_size / max(info.compress_size, 1)
        if info.file_size > LARGE_ENTRY_BYTES and ratio > lim.max_compression_ratio:
            raise ArchiveError(label, f"entry {info.filename!r} unpacks to "
                                      f"{format_bytes(info.file_size)} from "
                                      f"{format_bytes(info.compress_size)}, a compression "
                                      f"ratio of {ratio:.0f}, above the limit of "
                                      f"{lim.max_compression_ratio:g} (a zip bomb?); "
                               + _raise_hint(ENV_MAX_COMPRESSION_RATIO,
                                             f"{max(2 * ratio, 1000):.0f}"))
    if total > lim.max_unpacked_bytes:
        raise ArchiveError(label, f"unpacks to {format_bytes(total)}, above the limit of "
                                  f"{format_bytes(lim.max_unpacked_bytes)}; "
                           + _raise_hint(ENV_MAX_UNPACKED_BYTES,
                                         f"{-(-total // 1024 ** 3) + 1}G"))
    ratio = total / max(packed, 1)
    if total > LARGE_ENTRY_BYTES and ratio > lim.max_compression_ratio:
        raise ArchiveError(label, f"its {len(infos)} entries unpack to {format_bytes(total)} "
                                  f"from {format_bytes(packed)}, a compression ratio of "
                                  f"{ratio:.0f}, above the limit of "
                                  f"{lim.max_compression_ratio:g} (a zip bomb?); "
                           + _raise_hint(ENV_MAX_COMPRESSION_RATIO,
                                         f"{max(2 * ratio, 1000):.0f}"))
    # the ratio limit on the total: entries compressed above it may unpack to 1 MiB
    # together, however small each is and however much incompressible padding is beside
    # them (a padded bomb keeps every entry and the whole archive under the ratio)
    dense = [i for i in infos
             if i.file_size / max(i.compress_size, 1) > lim.max_compression_ratio]
    dense_total = sum(i.file_size for i in dense)
    if dense_total > LARGE_ENTRY_BYTES:
        worst = max(dense, key=lambda i: i.file_size / max(i.compress_size, 1))
        worst_ratio = worst.file_size / max(worst.compress_size, 1)
        raise ArchiveError(label, f"{len(dense)} of its entries are compressed above the ratio "
                                  f"limit of {lim.max_compression_ratio:g} (up to "
                                  f"{worst_ratio:.0f}, entry {worst.filename!r}) and unpack "
                                  f"together to {format_bytes(dense_total)}, above the "
                                  f"{format_bytes(LARGE_ENTRY_BYTES)} such entries may unpack "
                                  "to together (a zip bomb padded with incompressible data?); "
                           + _raise_hint(ENV_MAX_COMPRESSION_RATIO,
                                         f"{max(2 * worst_ratio, 1000):.0f}"))
    return infos


# ----------------------------------------------------------------------------- unpacking

def extract(path, into, label: Optional[str] = None, *, kind: str = "",
            limits: Optional[Limits] = None) -> Path:
    """Unpack the zip archive ``path`` into the folder ``into`` (made if missing; it must
    be empty or new) and return ``into``.

    First `check_archive` (nothing written if it refuses) and the free space of ``into``;
    then each entry is written in chunks, counting: an entry that yields more than its
    header declared, or an archive that passes the limit on unpacked bytes, stops at once.
    A corrupt entry (a CRC that does not match, a compressed stream cut short) is an
    `ArchiveError` naming it. On any failure what was written is removed.
    """
    path = Path(path)
    label = str(label or path)
    lim = limits or current_limits()
    infos = check_archive(path, label, kind=kind, limits=lim)
    into = Path(into)
    made = not into.exists()
    into.mkdir(parents=True, exist_ok=True)
    if not made and any(into.iterdir()):
        raise ValueError(f"extract {label}: the folder {into} is not empty")
    root = into.resolve()
    total = sum(i.file_size for i in infos)
    try:
        free = shutil.disk_usage(root).free
        if total > free:
            raise OSError(errno.ENOSPC, f"unpacking {label} needs {format_bytes(total)} but "
                                        f"the folder has {format_bytes(free)} free", str(root))
        written = 0
        with zipfile.ZipFile(path) as z:
            for info in infos:
                target = (root / info.filename).resolve()
                if target != root and root not in target.parents:
                    raise ArchiveError(label, f"entry {info.filename!r} would unpack outside "
                                              "its folder")
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                try:
                    entry = _write_entry(z, info, target, label, lim, written)
                except ArchiveError:
                    raise
                except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError,
                        RuntimeError) as exc:
                    raise CorruptArchiveError(label, f"corrupt: entry {info.filename!r} cannot "
                                                     f"be unpacked ({type(exc).__name__}: "
                                                     f"{exc})") from None
                except (NotADirectoryError, FileExistsError, IsADirectoryError) as exc:
                    raise ArchiveError(label, f"entry {info.filename!r} clashes with another "
                                              f"entry ({exc.strerror})") from None
                written += entry
                if entry != info.file_size:
                    raise CorruptArchiveError(label, f"corrupt: entry {info.filename!r} unpacks "
                                                     f"to {entry:,} bytes, not the "
                                                     f"{info.file_size:,} its header declares")
    except BaseException:
        if made:
            shutil.rmtree(into, ignore_errors=True)
        else:
            for child in list(into.iterdir()):
                if child.is_dir() and not child.is_symlink():
                    shutil.rmtree(child, ignore_errors=True)
                else:
                    child.unlink(missing_ok=True)
        raise
    return into


def _write_entry(z: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path, label: str,
                 lim: Limits, written: int) -> int:
    """One entry into ``target`` in chunks, counting; returns the bytes written."""
    entry = 0
    with z.open(info) as src, open(target, "xb") as dst:
        while True:
            chunk = src.read(_CHUNK)
            if not chunk:
                return entry
            entry += len(chunk)
            if entry > info.file_size:
                raise CorruptArchiveError(label, f"entry {info.filename!r} unpacks to more than "
                                                 f"the {format_bytes(info.file_size)} its header "
                                                 "declares (a lying header)")
            if written + entry > lim.max_unpacked_bytes:
                raise ArchiveError(label, "unpacks to more than the limit of "
                                          f"{format_bytes(lim.max_unpacked_bytes)}; "
                                   + _raise_hint(ENV_MAX_UNPACKED_BYTES, "8G"))
            dst.write(chunk)


# --------------------------------------------------------------------------- FMU contents

#: Where fmpy's container FMU lists its components (name, path, modelIdentifier, FMI version)
CONTAINER_CONFIG = "resources/container.json"
#: FMI 2.0.4 §2.3: the platform folders of binaries/ and their shared-library extensions
LIBRARY_EXTENSIONS = {"win32": ".dll", "win64": ".dll", "linux32": ".so", "linux64": ".so",
                      "darwin32": ".dylib", "darwin64": ".dylib"}
#: The FMI 3.0 platform tuple of an FMI 2.0 platform (an FMI 3 component's binaries/ folder)
FMI3_PLATFORMS = {"win32": "x86-windows", "win64": "x86_64-windows", "linux32": "x86-linux",
                  "linux64": "x86_64-linux", "darwin64": "x86_64-darwin"}


def binary_platforms(names: Sequence[str], model_identifier: str,
                     folder: str = "") -> Dict[str, str]:
    """``{platform: archive path}`` of the binaries ``<folder>binaries/<platform>/
    <model_identifier>.<dll|so|dylib>`` among the archive entries ``names``; a platform
    FMI 2.0 names must have its own extension (``.so`` for linux64 ...), another platform
    folder any of the three."""
    out = {}
    for name in names:
        if not name.startswith(folder):
            continue
        parts = name[len(folder):].split("/")
        if len(parts) != 3 or parts[0] != "binaries" or not parts[1]:
            continue
        platform, file = parts[1], parts[2]
        wanted = LIBRARY_EXTENSIONS.get(platform)
        allowed = (wanted,) if wanted else (".dll", ".so", ".dylib")
        if any(file == model_identifier + ext for ext in allowed):
            out[platform] = name
    return out


def container_components(archive: zipfile.ZipFile) -> Optional[List[dict]]:
    """The components of an fmpy container FMU, as its ``resources/container.json`` lists
    them (``name``, ``path``: the folder under ``resources/`` it is unpacked in,
    ``modelIdentifier``, ``fmiMajorVersion``); None for an FMU that is not one."""
    import json
    try:
        config = json.loads(archive.read(CONTAINER_CONFIG))
    except (KeyError, ValueError):
        return None
    components = config.get("components") if isinstance(config, dict) else None
    if not isinstance(components, list) or not all(
            isinstance(c, dict) and isinstance(c.get("path"), str)
            and isinstance(c.get("modelIdentifier"), str) for c in components):
        return None
    return components


def missing_platforms(names: Sequence[str], platforms, components) -> List[Tuple[str, str, str]]:
    """``[(platform, component name, binary it lacks)]``: for each of ``platforms`` (FMI
    2.0 platform folders the container declares), the components of
    `container_components` without a binary for it. A container FMU runs on a platform
    only where every component FMU it unpacks has one."""
    missing = []
    for platform in sorted(platforms):
        for c in components:
            folder = f"resources/{c['path']}/"
            fmi3 = str(c.get("fmiMajorVersion", "2")) == "3"
            folder_platform = FMI3_PLATFORMS.get(platform, platform) if fmi3 else platform
            if folder_platform not in binary_platforms(names, c["modelIdentifier"], folder):
                ext = LIBRARY_EXTENSIONS.get(platform, "")
                missing.append((platform, str(c.get("name", c["path"])),
                                f"{folder}binaries/{folder_platform}/{c['modelIdentifier']}{ext}"))
    return missing
