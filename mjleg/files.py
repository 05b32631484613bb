"""Output files: checked before any work starts, locked against a second run, written atomically.

* :func:`check_output` tells, before a simulation starts, whether a path can be written (it is not a folder,
  its parent is a folder, the folder accepts a new file, an existing file is writable) and raises
  :class:`~mjleg.errors.OutputError` naming the path and the reason.
* :class:`OutputLock` is an advisory lock per output (``<path>.lock`` holding the owner's pid, locked with
  ``flock``): a second run on the same output is refused with the other run's pid; a lock whose process is
  gone is taken over (the lock's ``stale_pid`` says whose it was).
* :func:`atomic_write_bytes` writes through a temporary file in the same folder and an atomic rename, so a
  reader never sees a half-written file; a replaced file keeps its permission bits (and, for root, its
  owner), a new file gets the umask's mode (0666 & ~umask), as any other program's output would. An output
  that is a symbolic link is written through to the file it points to (:func:`output_target`): the link
  stays a link. A failed write (a full disk, a quota, an I/O error) raises
  :class:`~mjleg.errors.OutputError` naming the file; the temporary file is removed and an existing file
  is left as it was.

Foundation layer: imports only the standard library and :mod:`mjleg.errors`.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

from mjleg.errors import OutputError

__all__ = [
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output",
    "check_output_dir",
    "new_file_mode",
    "OutputLock",
    "locked_outputs",
    "replace_atomically",
    "output_target",
]


def output_target(path: str | Path) -> Path:
    """The file an output path writes: the target of a symbolic link (followed to the end, also when the
    target does not exist yet), else the path itself."""
    p = Path(path)
    return Path(os.path.realpath(p)) if p.is_symlink() else p


def _write_failed(p: Path, exc: OSError) -> OutputError:
    """One line naming the file and the reason (e.g. no space left on the device)."""
    return OutputError(f"{p}: cannot write it ({exc.strerror or exc}); nothing was written, an existing file "
                       "is unchanged")


def new_file_mode() -> int:
    """Permission bits a new file gets from the process's umask (``0o666 & ~umask``)."""
    try:  # Linux: read it without changing it (os.umask is process-wide and not thread-safe)
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _read_only_reason(p: Path, st: os.stat_result) -> str | None:
    """Why an existing file ``p`` must not be replaced, or ``None``.

    A file the user cannot write is refused even though an atomic rename could replace it (the folder is
    writable): the user marked it read-only. ``os.access`` answers for a normal user; root may write
    anything, so for root a file without any write permission bit (e.g. 0444) counts as read-only too.
    """
    mode = stat.S_IMODE(st.st_mode)
    if not os.access(p, os.W_OK) or (os.geteuid() == 0 and not mode & 0o222):
        return f"the file is read-only (mode {mode:04o}); make it writable (chmod u+w) or choose another path"
    return None


def _nearest_existing(p: Path) -> Path:
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _probe_folder(folder: Path, shown: Path) -> None:
    """Create and delete a file in ``folder`` (the only honest test: permissions, read-only file systems,
    root)."""
    if not folder.is_dir():
        raise OutputError(f"{shown}: cannot write there: {folder} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".mjleg-probe-", dir=folder)
    except OSError as exc:
        raise OutputError(f"{shown}: cannot write in {folder} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(tmp)


def _check_parents(p: Path, shown: str, verb: str) -> None:
    """The nearest existing parent of ``p`` must be a folder."""
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{shown}: {verb}: {parent} is a file, not a folder")
            return


def check_output(path: str | Path, *, what: str = "output") -> Path:
    """Check that the file ``path`` can be written (or replaced); missing parent folders are allowed (they
    are created when writing, so the nearest existing one must accept new entries).

    Args:
        path: the output file.
        what: what it is, for the message (e.g. ``"--json"``).

    Returns:
        ``path`` as a :class:`~pathlib.Path` (a symbolic link as given, not its target).

    Raises:
        OutputError: the path is a folder, a parent is a file, the folder cannot be written or the file is
            read-only. The message names ``what``, the path and the reason.
    """
    shown = f"{what} {path}"
    p = output_target(path)  # a symbolic link is checked as the file it points to
    if p.is_dir():
        raise OutputError(f"{shown}: is a folder; give a file name")
    _check_parents(p, shown, "cannot write there")
    try:
        st = p.stat()
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputError(f"{shown}: cannot use it ({exc.strerror or exc})") from None
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{shown}: is not a regular file")
        reason = _read_only_reason(p, st)
        if reason:
            raise OutputError(f"{shown}: {reason}")
    _probe_folder(_nearest_existing(p) if st is None else p.parent, Path(shown))
    return Path(path)


def check_output_dir(path: str | Path, *, what: str = "output folder") -> Path:
    """Check that the folder ``path`` exists and accepts new files, or can be created.

    Raises:
        OutputError: the path is a file, a parent is a file, or the folder cannot be written.
    """
    p = Path(path)
    shown = Path(f"{what} {p}")
    if p.exists() and not p.is_dir():
        raise OutputError(f"{shown}: is a file, not a folder")
    _check_parents(p, str(shown), "cannot create it")
    _probe_folder(p if p.is_dir() else _nearest_existing(p), shown)
    return p


def replace_atomically(tmp: str | Path, path: str | Path) -> Path:
    """Move the finished temporary file ``tmp`` onto ``path``: an existing file's permission bits (and, for
    root, its owner) are kept, a new file gets :func:`new_file_mode`; a read-only target is refused.

    ``tmp`` must be in the same folder as the file written (:func:`output_target` of ``path``: a symbolic
    link is written through to its target; a rename, not a copy). It is removed on failure.

    Raises:
        OutputError: the target is read-only, or the rename failed (the message names the file).
    """
    p, t = output_target(path), Path(tmp)
    try:
        try:
            st = p.stat()
        except FileNotFoundError:
            os.chmod(t, new_file_mode())
        else:
            reason = _read_only_reason(p, st)
            if reason:
                raise OutputError(f"{p}: {reason}")
            os.chmod(t, stat.S_IMODE(st.st_mode))
            if os.geteuid() == 0 and (st.st_uid, st.st_gid) != (os.getuid(), os.getgid()):
                with contextlib.suppress(OSError):
                    os.chown(t, st.st_uid, st.st_gid)
        os.replace(t, p)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(t)
        if isinstance(exc, OSError):
            raise _write_failed(p, exc) from None
        raise
    return Path(path)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder and an atomic rename (see
    :func:`replace_atomically` for the permissions; a symbolic link is written through to its target).

    Raises:
        OutputError: the file cannot be written (full disk, permissions, I/O error), naming it.
    """
    p = output_target(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    except OSError as exc:
        raise _write_failed(p, exc) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _write_failed(p, exc) from None
        raise
    replace_atomically(tmp, p)
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Text variant of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


class OutputLock:
    """Advisory lock on one output: the file ``<path>.lock`` holds the owner's pid under an ``flock``.

    Use as a context manager (or :meth:`acquire` / :meth:`release`). The kernel drops an ``flock`` when its
    process ends, however it ends, so a lock file left by a killed run is *stale*: it is taken over and its
    pid kept in :attr:`stale_pid` (the CLI prints a note). Locks are advisory: only mjleg runs honour them.

    Attributes:
        path: the output being protected.
        lock_path: ``<path>.lock``.
        stale_pid: pid found in a stale lock file that was taken over, else ``None``.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self.stale_pid: int | None = None
        self._fd: int | None = None

    @staticmethod
    def _read_pid(fd: int) -> int | None:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 64).decode("ascii", "replace").strip()
        return int(text) if text.isdigit() else None

    def acquire(self) -> OutputLock:
        """Take the lock.

        Raises:
            OutputError: another live process holds it (the message names its pid), or the lock file cannot
                be created.
        """
        self.lock_path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(10):
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            except OSError as exc:
                if exc.errno == errno.ELOOP:  # a symbolic link: never followed, never truncated
                    raise OutputError(
                        f"{self.path}: its lock file {self.lock_path} is a symbolic link; mjleg does not "
                        "follow it (remove the link)") from None
                raise OutputError(
                    f"{self.path}: cannot create the lock file {self.lock_path} ({exc.strerror or exc})"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    os.close(fd)
                    raise OutputError(f"{self.path}: cannot lock {self.lock_path} ({exc.strerror})") from None
                pid = self._read_pid(fd)
                os.close(fd)
                who = f"pid {pid}" if pid is not None else "another process"
                raise OutputError(
                    f"{self.path}: another mjleg run ({who}) is writing this output (lock {self.lock_path}); "
                    "wait for it to finish or choose another output"
                ) from None
            try:  # the holder may have removed the file between our open and our flock: retry on a new one
                same = os.path.samestat(os.fstat(fd), os.stat(self.lock_path))
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            old = self._read_pid(fd)
            if old is not None and old != os.getpid():  # we hold the flock, so its writer is gone
                self.stale_pid = old
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
            self._fd = fd
            return self
        raise OutputError(
            f"{self.path}: the lock file {self.lock_path} keeps changing; is another run starting?")

    def release(self) -> None:
        """Remove the lock file and drop the lock (no error if not held)."""
        if self._fd is None:
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.lock_path)
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def check_not_inputs(outputs: Mapping[str, Path], inputs: Mapping[str, Path | None]) -> None:
    """Refuse an output that is the same file as an input (``os.path.samefile``: through links and other
    spellings of the path too), before any work: writing it would destroy the input.

    Raises:
        OutputError: naming both flags and the path.
    """
    for out_what, out in outputs.items():
        for in_what, src in inputs.items():
            if src is None or not Path(src).exists() or not out.exists():
                continue
            if os.path.samefile(out, src):
                raise OutputError(f"{out_what} {out}: is the input {in_what} {src}; writing it would "
                                  "destroy the input: choose another output")


@contextlib.contextmanager
def locked_outputs(
    files: Mapping[str, Path | None],
    *,
    folders: Mapping[str, Path | None] | None = None,
    notes: list[str] | None = None,
    inputs: Mapping[str, Path | None] | None = None,
) -> Iterator[None]:
    """Check and lock several outputs for the duration: ``files`` and ``folders`` map what each is (e.g.
    ``"--json"``) to its path (``None``: not requested). A stale lock taken over adds a line to ``notes``.
    ``inputs`` (what each is to its path): an output that is one of them is refused
    (:func:`check_not_inputs`).

    Every path is checked before any is locked, so a bad path is reported before a lock file appears.

    Raises:
        OutputError: a path cannot be written or is locked by another run.
    """
    wanted = [(w, Path(p), False) for w, p in files.items() if p is not None]
    wanted += [(w, Path(p), True) for w, p in (folders or {}).items() if p is not None]
    for what, p, is_folder in wanted:
        (check_output_dir if is_folder else check_output)(p, what=what)
    check_not_inputs({w: p for w, p, _ in wanted}, inputs or {})
    with contextlib.ExitStack() as stack:
        for what, p, _ in wanted:
            lock = stack.enter_context(OutputLock(p))
            if lock.stale_pid is not None and notes is not None:
                notes.append(
                    f"{what} {p}: took over the stale lock of pid {lock.stale_pid} (that run is gone)")
        yield
