"""How work starts and stops: signals, temporary folders, output folders, named OS errors.

Signals between steps, never inside an FMU call
-----------------------------------------------
Python runs a signal handler between bytecodes of the main thread, and that includes the
bytecodes a Python FMU (pythonfmu) runs inside an ``fmi2DoStep`` called from the master:
Python's default SIGINT handler then raises KeyboardInterrupt inside the FMU, which
pythonfmu turns into ``fmi2Fatal`` (and sometimes a crash of the host). So while work runs
(`deferred_signals`), SIGINT and SIGTERM only note that they came; the work looks at
`pending_signal` where it can stop cleanly (between blocks of steps, between runs, between
checks) and raises `Interrupted`, a KeyboardInterrupt, after it has written what it had
computed and freed every FMU. The CLI exits with 128 + the signal's number (130, 143).

Temporary folders that outlive a kill -9
----------------------------------------
`temporary_directory` names its folders ``mrsc_<kind>_<pid>_<random>`` in the system's
temporary folder and removes them when the work ends (also on an exception or a signal).
A process killed with SIGKILL cannot remove its own: the next time the package starts work
(`remove_stale_folders`), it removes the ``mrsc_*`` folders whose process no longer lives.
A folder whose process lives is never touched (a reused pid only delays its removal).

An output folder belongs to one run at a time
---------------------------------------------
`OutputFolder` takes an exclusive lock (``flock``, released by the operating system when the
process ends, however it ends) on ``<folder>/.mr-cosim.lock``, which names the holder; a
second run into the same folder is refused with that name. Every command that writes a
folder takes it (run, compare, sweep, inverse; export-system on the folder of its FMU). The
lock file is opened without following a link: a symbolic link, a hard link or anything but
a regular file in its place is refused (`OutputFolderRefused`, a `UsageError`: exit 2).
The holder removes the lock file when its block ends, before it releases the lock; so a
process that takes the lock checks that the file it locked is still the one of that name
(else it was removed meanwhile: it tries again on the new one). Only the holder removes it,
and never a lock file that another process holds; after a ``kill -9`` it stays, unheld, and
the next command takes it.
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Iterator, Optional

from cosim.errors import Interrupted, OutputFolderBusy, OutputFolderRefused

__all__ = ["deferred_signals", "note_signal", "pending_signal", "check_signals",
           "exit_code", "temporary_directory", "make_temporary_directory", "remove_stale_folders", "OutputFolder",
           "write_whole", "os_error_message", "PREFIX"]

#: Every temporary folder of the package starts with this.
PREFIX = "mrsc_"
_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state = {"depth": 0, "pending": None, "previous": {}}
_lock = threading.Lock()


def _note(signum, _frame):
    if _state["pending"] is None:
        _state["pending"] = signum


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """While the block runs, SIGINT and SIGTERM are noted, not acted on (see the module
    docstring). Re-entrant; a no-op outside the main thread. The work looks at a signal
    inside the block (`check_signals`, `pending_signal`); when the outermost block ends the
    note is cleared, so that it cannot stop later, unrelated work."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with _lock:
        outer = _state["depth"] == 0
        if outer:
            _state["pending"] = None
            _state["previous"] = {s: signal.signal(s, _note) for s in _SIGNALS}
        _state["depth"] += 1
    try:
        yield
    finally:
        with _lock:
            _state["depth"] -= 1
            if _state["depth"] == 0:
                for s, handler in _state["previous"].items():
                    signal.signal(s, handler)
                _state["previous"] = {}
                _state["pending"] = None  # looked at inside the block, or not at all


def note_signal(signum: int) -> None:
    """Note ``signum`` as if it had come inside the block: a signal that came before it,
    recorded by the caller's own handler (``cosim.cli.main``: while the modules were imported),
    handed over without a gap. Ignored outside a block (nothing would look at it)."""
    if _state["depth"] and _state["pending"] is None:
        _state["pending"] = int(signum)


def pending_signal() -> Optional[int]:
    """The signal that came while signals were deferred, or None."""
    return _state["pending"]


def check_signals(where: str = "", time: Optional[float] = None) -> None:
    """Raise `Interrupted` if a signal came (call it where the work can stop cleanly)."""
    signum = _state["pending"]
    if signum is not None:
        raise Interrupted(signum, where, time)


def exit_code(exc: Interrupted) -> int:
    """The shell's convention: 128 + the signal's number (130 for SIGINT, 143 for SIGTERM)."""
    return 128 + exc.signal


# ----------------------------------------------------------------------------- temp folders

_STALE_NAME = re.compile(rf"^{PREFIX}[a-z_]+?_(\d+)_")
_swept: dict = {}  # the folders swept of stale leftovers by this process


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it lives, as another user
        return True
    except OSError:
        return True  # cannot tell: leave it
    return True


def remove_stale_folders(root: Optional[Path] = None) -> list:
    """Remove the ``mrsc_<kind>_<pid>_*`` folders under ``root`` (default: the system's
    temporary folder) whose process no longer lives; returns what was removed."""
    if os.name != "posix":
        return []
    root = Path(root or tempfile.gettempdir())
    removed = []
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = _STALE_NAME.match(entry.name)
        if match is None or not entry.is_dir() or entry.is_symlink():
            continue
        if _alive(int(match.group(1))):
            continue
        shutil.rmtree(entry, ignore_errors=True)
        if not entry.exists():
            removed.append(entry)
    return removed


def make_temporary_directory(kind: str, dir=None) -> Path:
    """A new folder ``mrsc_<kind>_<pid>_<random>`` (in ``dir``, default the system's
    temporary folder) that the caller removes; the first call of a process first removes
    the stale folders of dead processes there."""
    if not re.fullmatch(r"[a-z][a-z_]*", kind):
        raise ValueError(f"kind must be lower-case letters and '_' but was {kind!r}")
    key = str(dir or "")
    if key not in _swept:
        _swept[key] = True
        remove_stale_folders(dir)
    return Path(tempfile.mkdtemp(prefix=f"{PREFIX}{kind}_{os.getpid()}_", dir=dir))


@contextlib.contextmanager
def temporary_directory(kind: str, dir=None) -> Iterator[Path]:
    """`make_temporary_directory`, removed when the block ends (an exception or a signal
    included)."""
    path = make_temporary_directory(kind, dir)
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


# ----------------------------------------------------------------------------- output folders


def new_file_mode() -> int:
    """The mode ``open()`` gives a new file: 0o666 less the user's umask (0o644 under umask
    022). Read from /proc where it can be, because ``os.umask`` only reads it by setting it,
    for a moment, for every thread of the process."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def replaced_whole(path, binary: bool = False, newline: Optional[str] = None):
    """A file to write ``path``'s new content to, whole or not at all: a temporary file in
    the same folder, with the mode ``open()`` would give (`new_file_mode`, not mkstemp's
    0600), synced and renamed to ``path`` when the block ends; on an error (a full disk)
    it is removed and the error raised, and ``path`` is as it was. Text is UTF-8."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, new_file_mode())
        with os.fdopen(fd, "wb" if binary else "w",
                       **({} if binary else {"encoding": "utf-8", "newline": newline})) as f:
            fd = None
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if fd is not None:
            os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_whole(path, text: str) -> Path:
    """Write ``text`` to ``path`` whole or not at all (`replaced_whole`)."""
    with replaced_whole(path) as f:
        f.write(text)
    return Path(path)


def os_error_message(exc: OSError, what: str = "", hint: str = "") -> str:
    """One line for an operating-system error: what failed, the path, and what to do."""
    path = exc.filename or ""
    reason = exc.strerror or str(exc)
    advice = hint
    if not advice:
        advice = {
            errno.ENOSPC: "free disk space or choose another folder",
            errno.EFBIG: "the file is larger than this process may write (ulimit -f); "
                         "record less (--output-interval, --record) or raise the limit",
            errno.EDQUOT: "the disk quota is used up; free space or choose another folder",
            errno.EACCES: "choose a folder you may write to",
            errno.EPERM: "choose a folder you may write to",
            errno.EROFS: "the file system is read-only; choose another folder",
            errno.ENOTDIR: "a file is in the way of that folder; choose another path",
            errno.EEXIST: "a file of that name is in the way; choose another path",
            errno.EISDIR: "that is a folder; give a file name",
            errno.ENOENT: "check the path",
        }.get(exc.errno, "")
    text = f"{what + ': ' if what else ''}{reason}" + (f": {path}" if path else "")
    return text + (f" ({advice})" if advice else "")


class OutputFolder:
    """An output folder held by this process for the time of a ``with`` block.

    Creates the folder (a named `OSError` if it cannot: a file in the way, no permission),
    checks that it is writable, and takes the lock; `OutputFolderBusy` names the holder if
    another process has it. Re-entrant within one process (a sweep's runs inside it).
    """

    LOCK = ".mr-cosim.lock"
    _held: dict = {}

    def __init__(self, path, command: str = ""):
        self.path = Path(path)
        self.command = command or " ".join(["mr-cosim", *sys.argv[1:2]]) or "mr-cosim"
        self._fh = None
        self._locked = False

    def __enter__(self) -> Path:
        key = str(self.path.resolve()) if self.path.exists() else str(self.path.absolute())
        if key in self._held:
            self._held[key] += 1
            self._key = key
            return self.path
        if self.path.exists() and not self.path.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "the output folder is a file",
                                     str(self.path))
        self.path.mkdir(parents=True, exist_ok=True)
        if not os.access(self.path, os.W_OK | os.X_OK):
            raise PermissionError(errno.EACCES, "the output folder is not writable",
                                  str(self.path))
        fh = self._lock()
        fh.seek(0)
        fh.truncate()
        fh.write(json.dumps({"pid": os.getpid(), "command": self.command,
                             "started": time.strftime("%Y-%m-%dT%H:%M:%S")}) + "\n")
        fh.flush()
        self._fh = fh
        self._key = key
        self._held[key] = 1
        return self.path

    def _lock(self):
        """The lock file, open and locked (`OutputFolderBusy` if another process holds it):
        tried again while the file locked is no longer the one of that name (its holder
        removed it between our open and our lock, `__exit__`)."""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: no lock, as before
            return self._open_lock(self.path / self.LOCK)
        while True:
            fh = self._open_lock(self.path / self.LOCK)
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.seek(0)
                holder = fh.read().strip()
                fh.close()
                try:
                    info = json.loads(holder)
                    who = f"{info.get('command', 'mr-cosim')} (pid {info.get('pid')}, since " \
                          f"{info.get('started')})"
                except ValueError:
                    who = "another mr-cosim process"
                raise OutputFolderBusy(f"the output folder {self.path} is in use by {who}; "
                                       "wait for it to end or choose another folder") from None
            if self._still_named(fh):
                self._locked = True
                return fh
            fh.close()  # removed by the holder that ended meanwhile: the new one

    def _still_named(self, fh) -> bool:
        """Whether the file ``fh`` has open is the one named ``LOCK`` in the folder."""
        try:
            named = os.stat(self.path / self.LOCK, follow_symlinks=False)
        except FileNotFoundError:
            return False
        mine = os.fstat(fh.fileno())
        return (named.st_dev, named.st_ino) == (mine.st_dev, mine.st_ino)

    def _open_lock(self, lock: Path):
        """The lock file, opened without following a link (``O_NOFOLLOW``): a symbolic link
        or anything but a regular file of one link in its place is refused, named (a lock
        that followed it would empty what it points to)."""
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | \
            getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
        what = None
        try:
            fd = os.open(lock, flags, 0o644)
        except OSError as exc:
            if exc.errno not in (errno.ELOOP, errno.EISDIR, errno.ENXIO, errno.EMLINK):
                raise
            fd = None
            what = "a symbolic link" if lock.is_symlink() else \
                "a folder" if lock.is_dir() else "not a regular file"
        if fd is not None:
            import stat
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode):
                what = "not a regular file"
            elif info.st_nlink != 1:
                what = f"a regular file with {info.st_nlink} hard links"
            if what is not None:
                os.close(fd)
        if what is not None:
            target = f" (to {os.readlink(lock)})" if lock.is_symlink() else ""
            raise OutputFolderRefused(
                f"the lock file {lock} of the output folder {self.path} is {what}{target}; "
                f"mr-cosim writes its own regular file there: remove {lock.name} or choose "
                "another folder")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "r+")

    def __exit__(self, *exc) -> None:
        self._held[self._key] -= 1
        if self._held[self._key] == 0:
            del self._held[self._key]
            if self._fh is not None:
                with contextlib.suppress(OSError):
                    self._fh.seek(0)
                    self._fh.truncate()
                    if self._locked and self._still_named(self._fh):
                        # removed while held, so no other process holds it; one that opened
                        # it meanwhile finds it gone once it locks it (_lock) and retries
                        os.unlink(self.path / self.LOCK)
                self._fh.close()  # releases the lock
