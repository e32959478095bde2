"""Safe loading and atomic writing of files (npz, json, directories).

Atomic writes go through a temporary sibling, ``.NAME.PID.XXXXXXXX.tmp[.ext]`` (a directory's old copy,
for the instant of its replacement, ``.NAME.old-PID``), renamed into place. A process killed meanwhile
leaves it behind; the next atomic write of the same NAME removes it (`remove_stale_temps`).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import re
import shutil
import tempfile
import time
import zipfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from h2r.errors import H2RError


def load_npz(path: str | os.PathLike, skip: Iterable[str] = (),
             only: Iterable[str] | None = None) -> dict[str, np.ndarray]:
    """Load every array of an ``.npz`` file into memory (those named in ``skip`` are left out; their names map to
    None; with ``only``, just those of its names the file has), refusing pickled objects."""
    path = Path(path)
    if not path.is_file():
        raise H2RError(f"{path}: no such file")
    with open(path, "rb") as file:
        if file.read(4) != b"PK\x03\x04":
            raise H2RError(f"{path}: not an .npz file (expected a zip archive of .npy arrays, as np.savez writes)")
    try:
        with np.load(path, allow_pickle=False) as data:
            keys = data.files if only is None else [key for key in data.files if key in set(only)]
            return {key: None if key in skip else data[key] for key in keys}
    except ValueError as exc:
        if "pickle" in str(exc).lower() or "object" in str(exc).lower():
            raise H2RError(f"{path}: contains pickled objects, which h2r never loads; "
                           "save plain numeric/string arrays with np.savez") from None
        raise H2RError(f"{path}: not a readable .npz file ({exc})") from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise H2RError(f"{path}: not a readable .npz file ({str(exc)[:160]})") from None


class DiskFrames:
    """An array kept on disk and read on demand along its first axis (``frames[i]``, ``frames[a:b]`` give
    ndarrays; ``np.asarray(frames)`` reads it whole): a long clip's images without holding them. Reads go
    through ``pread``, not a memory map, so what was read is not kept resident. ``divide_by`` turns the stored
    values into float32 divided by it (``depth_mm`` into metres)."""

    def __init__(self, file: Any, offset: int, shape: tuple[int, ...], dtype: np.dtype,
                 divide_by: float | None = None):
        self._file, self._offset, self.stored_dtype = file, offset, np.dtype(dtype)
        self.shape, self.divide_by = tuple(shape), divide_by
        self.dtype = np.dtype(np.float32) if divide_by is not None else self.stored_dtype
        self.ndim = len(self.shape)
        self._row_bytes = int(np.prod(self.shape[1:], dtype=np.int64)) * self.stored_dtype.itemsize

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        if isinstance(key, (int, np.integer)):
            index = range(len(self))[key]
            return self._read(index, index + 1)[0]
        if isinstance(key, slice) and key.step in (None, 1):
            start, stop, _ = key.indices(len(self))
            return self._read(start, max(start, stop))
        return np.asarray(self)[key]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        frames = self._read(0, len(self))
        return frames if dtype is None else frames.astype(dtype)

    def _read(self, start: int, stop: int) -> np.ndarray:
        buffer = bytearray((stop - start) * self._row_bytes)
        if os.preadv(self._file.fileno(), [buffer], self._offset + start * self._row_bytes) != len(buffer):
            raise H2RError(f"{getattr(self._file, 'name', 'a clip file')}: ended early; the file is truncated")
        frames = np.frombuffer(buffer, self.stored_dtype).reshape((stop - start, *self.shape[1:]))
        return frames if self.divide_by is None else frames.astype(np.float32) / np.float32(self.divide_by)


def npz_frames(path: str | os.PathLike, keys: Mapping[str, float | None]) -> dict[str, DiskFrames]:
    """`DiskFrames` of the arrays ``keys`` (name: ``divide_by`` or None) of an ``.npz`` that holds them: stored
    members are read in place, compressed ones are first inflated into an anonymous temporary file (removed
    when no longer used, or when the process ends)."""
    path = Path(path)
    out = {}
    try:
        with zipfile.ZipFile(path) as archive:
            for key, divide_by in keys.items():
                info = archive.getinfo(f"{key}.npy")
                if info.compress_type == zipfile.ZIP_STORED:
                    file = open(path, "rb")
                    file.seek(info.header_offset)
                    local = file.read(30)  # the local file header: its name and extra field lengths at 26 and 28
                    file.seek(info.header_offset + 30 + int.from_bytes(local[26:28], "little")
                              + int.from_bytes(local[28:30], "little"))
                else:
                    file = tempfile.TemporaryFile(dir=os.environ.get("H2R_SPILL_DIR"))
                    with archive.open(info) as member:
                        shutil.copyfileobj(member, file, 16 * 2**20)
                    file.seek(0)
                version = np.lib.format.read_magic(file)
                read_header = {(1, 0): np.lib.format.read_array_header_1_0,
                               (2, 0): np.lib.format.read_array_header_2_0}[version]
                shape, fortran, dtype = read_header(file)
                if fortran or dtype.hasobject:
                    raise H2RError(f"{path}: {key} is not a plain C-ordered numeric array; save it with np.savez")
                out[key] = DiskFrames(file, file.tell(), shape, dtype, divide_by)
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise H2RError(f"{path}: not a readable .npz file ({str(exc)[:160]})") from None
    return out


def check_writable(path: str | os.PathLike) -> None:
    """Fail early (before any work) when ``path`` cannot be created: a file where a folder of its path should
    be, or a folder this process may not write. ``path`` itself may exist (replacing it is checked elsewhere)."""
    path = Path(path)
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise H2RError(f"{path}: cannot be written, {ancestor} is a file, not a folder; choose another output")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise H2RError(f"{path}: cannot be written, folder {ancestor} is not writable; check its permissions "
                       "or choose another output")


def load_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file; a missing or damaged one is a one-line `H2RError` naming it."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise H2RError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise H2RError(f"{path}: not readable JSON ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__}); "
                       "rewrite it with the h2r command that made it") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temp_sibling(path: Path, suffix: str = "") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=f".tmp{suffix}", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
    return Path(tmp)


_PROCESS_START = time.time()  # temporaries without a pid (older versions) count as stale when older than this


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Remove the temporaries of atomic writes of ``path`` that killed processes left beside it; return them.

    Stale: its process (the pid in its name) is gone, or, for names without a pid, it predates this process.
    An old copy left by a directory replacement killed between its two renames is put back when ``path`` is
    missing.
    """
    path = Path(path)
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(?:(?P<pid>\d+)\.\w+\.tmp|old-(?P<old>\d+)|"
                         rf"(?P<legacy>\w{{8}})\.tmp)(?:\..*)?")
    removed = []
    for sibling in sorted(path.parent.glob(f".{glob_escape(path.name)}.*")):
        match = pattern.fullmatch(sibling.name)
        if not match:
            continue
        pid = int(match["pid"] or match["old"] or 0)
        if pid == os.getpid() or (pid and _pid_alive(pid)) or \
                (not pid and sibling.lstat().st_mtime >= _PROCESS_START):
            continue
        if match["old"] and not path.exists():
            os.replace(sibling, path)
            continue
        if sibling.is_dir() and not sibling.is_symlink():
            shutil.rmtree(sibling, ignore_errors=True)
        else:
            sibling.unlink(missing_ok=True)
        removed.append(sibling)
    return removed


def glob_escape(name: str) -> str:
    """``name`` with glob wildcards escaped."""
    return re.sub(r"([*?\[])", r"[\1]", name)


NPZ_COMPRESSLEVEL = 1  # zlib level: several times faster than numpy's default 6, files a little larger


def save_npz(path: str | os.PathLike, arrays: Mapping[str, Any], compressed: bool = True) -> None:
    """Write an ``.npz`` (readable by ``np.load``) atomically: temporary file in the same folder, then rename."""
    with NpzWriter(path, compressed) as npz:
        for key, value in arrays.items():
            npz.add(key, value)


class NpzWriter:
    """An ``.npz`` written array by array, an array also chunk by chunk along its first axis (`begin`, `append`),
    so that it need not be held whole; atomic like `save_npz` (used as a context manager: renamed into place on
    success, removed on error). Its arrays read back as `save_npz` writes them."""

    def __init__(self, path: str | os.PathLike, compressed: bool = True):
        self.path = Path(path)
        self._tmp = _temp_sibling(self.path, ".npz")
        mode = zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED
        self._zip = zipfile.ZipFile(self._tmp, "w", mode, compresslevel=NPZ_COMPRESSLEVEL if compressed else None)
        self._member: Any = None
        self._rows_left = 0
        self._row: tuple[tuple[int, ...], np.dtype] | None = None

    def add(self, key: str, value: Any) -> None:
        """Write a whole array."""
        self._end()
        with self._zip.open(f"{key}.npy", "w", force_zip64=True) as member:
            np.lib.format.write_array(member, np.asarray(value), allow_pickle=False)

    def begin(self, key: str, shape: tuple[int, ...], dtype: Any) -> None:
        """Start array ``key`` of ``shape``; its rows follow through `append`."""
        self._end()
        dtype = np.dtype(dtype)
        self._member = self._zip.open(f"{key}.npy", "w", force_zip64=True)
        header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": tuple(shape)}
        np.lib.format.write_array_header_1_0(self._member, header)
        self._rows_left, self._row = shape[0], (tuple(shape[1:]), dtype)

    def append(self, rows: np.ndarray) -> None:
        """Write the next rows ``(n, *shape[1:])`` of the array begun last."""
        assert self._member is not None and self._row is not None, "begin an array first"
        rows = np.asarray(rows)
        if rows.shape[1:] != self._row[0] or rows.dtype != self._row[1] or len(rows) > self._rows_left:
            raise ValueError(f"{self.path}: rows {rows.shape} {rows.dtype} do not continue the array "
                             f"({self._rows_left} more rows of {self._row[0]} {self._row[1]})")
        self._member.write(np.ascontiguousarray(rows).tobytes())
        self._rows_left -= len(rows)

    def _end(self) -> None:
        if self._member is not None:
            if self._rows_left:
                raise ValueError(f"{self.path}: {self._rows_left} rows of the last array were not written")
            self._member.close()
            self._member = None

    def __enter__(self) -> NpzWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        try:
            if exc_type is None:
                self._end()
            elif self._member is not None:
                self._member.close()  # the file is removed below
            self._zip.close()
            if exc_type is None:
                os.replace(self._tmp, self.path)
        finally:
            self._tmp.unlink(missing_ok=True)


def save_json(path: str | os.PathLike, obj: Any) -> None:
    """Write JSON atomically."""
    path = Path(path)
    tmp = _temp_sibling(path, ".json")
    try:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; it becomes ``path`` only if the block succeeds."""
    path = Path(path)
    tmp = _temp_sibling(path, suffix or path.suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary directory that replaces ``path`` only if the block succeeds.

    An existing non-empty ``path`` is an error unless ``overwrite`` is set.
    """
    path = Path(path)
    remove_stale_temps(path)
    if path.exists() and not path.is_dir():
        raise H2RError(f"{path}: exists and is not a directory")
    if path.is_dir() and any(path.iterdir()) and not overwrite:
        raise H2RError(f"{path}: exists and is not empty; pass --overwrite or choose another output")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
        if path.exists():
            old = path.with_name(f".{path.name}.old-{os.getpid()}")
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def one_writer(path: str | os.PathLike, what: str) -> Iterator[None]:
    """Hold this machine's advisory lock on ``path`` (a lock file in the temp folder, nothing beside ``path``);
    raise H2RError when another process holds it, e.g. a second ``h2r train`` into the same run folder."""
    key = hashlib.sha1(str(Path(path).resolve()).encode()).hexdigest()[:16]
    lock = Path(tempfile.gettempdir()) / f"h2r-{key}.lock"
    with open(lock, "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "unknown"
            raise H2RError(f"{path}: another process (pid {holder}) is writing {what} there; wait for it to finish "
                           "or choose another output") from None
        f.seek(0)
        f.truncate()
        f.write(str(os.getpid()))
        f.flush()
        try:
            yield
        finally:
            f.truncate(0)
