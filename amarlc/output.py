"""The files amarlc writes (docs/files.md): folders that appear whole or not at all, hold a marker listing what
amarlc wrote into them, and are replaced only when nothing else is in them and no input of the run; files
written whole (checkpoints); deterministic JSON and npz."""

from __future__ import annotations

import fcntl
import json
import math
import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO, Callable, Iterable, Iterator, Mapping, Sequence

from amarlc.diagnostics import AmarlcError, Diagnostic

MARKER = ".amarlc-output"
MARKER_FORMAT = "amarlc-output/1"
_TEMPORARY = re.compile(r"\.(.+)\.[a-z0-9_]{8}")  # what write_atomic leaves beside NAME when killed


def dumps(data) -> str:
    """Deterministic JSON: sorted keys, infinities as the string "infinity"."""
    return json.dumps(_clean(data), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def _clean(x):
    if isinstance(x, float):
        if math.isinf(x):
            return "infinity" if x > 0 else "-infinity"
        if math.isnan(x):
            return None
        return x
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


# --- what amarlc wrote: the marker ------------------------------------------------------------------


def marker_text(owned: Sequence[str]) -> str:
    """The marker of a folder into which amarlc writes the files `owned` lists (relative paths; in a run
    folder, patterns such as `tables/seed-*.npz` for the files written later)."""
    return "\n".join([MARKER_FORMAT,
                      "# Written by amarlc. Its next run replaces the files listed below (and the temporaries it",
                      "# leaves beside them) and nothing else: a folder holding any other file is refused.",
                      *owned]) + "\n"


def owned_by_marker(folder: Path) -> tuple[str, ...] | None:
    """What the marker of `folder` lists; None without a marker, or with an older amarlc's, which lists nothing."""
    try:
        lines = (Path(folder) / MARKER).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return None
    if not lines or lines[0] != MARKER_FORMAT:
        return None
    return tuple(line for line in lines[1:] if line and not line.startswith("#"))


def _matches(pattern: str, name: str) -> bool:
    return re.fullmatch(".*".join(map(re.escape, pattern.split("*"))), name) is not None


def _owns(patterns: Sequence[str], parts: tuple[str, ...]) -> bool:
    """The file at `parts` is amarlc's: the marker, a listed file, or a temporary beside one."""
    if parts == (MARKER,):
        return True
    temporary = _TEMPORARY.fullmatch(parts[-1])
    for pattern in patterns:
        segments = pattern.split("/")
        if len(segments) == len(parts) and all(map(_matches, segments[:-1], parts[:-1])) and (
                _matches(segments[-1], parts[-1]) or (temporary and _matches(segments[-1], temporary[1]))):
            return True
    return False


def _holds(patterns: Sequence[str], parts: tuple[str, ...]) -> bool:
    """The folder at `parts` is amarlc's: a listed file is inside it."""
    return any(len(segments) > len(parts) and all(map(_matches, segments, parts))
               for segments in (pattern.split("/") for pattern in patterns))


def foreign(folder: Path, patterns: Sequence[str]) -> list[str]:
    """What `folder` holds that its marker's `patterns` do not cover (relative paths, folders with a final '/')."""
    found: list[str] = []

    def walk(path: str, parts: tuple[str, ...]) -> None:
        with os.scandir(path) as entries:
            for entry in sorted(entries, key=lambda e: e.name):
                here = (*parts, entry.name)
                if entry.is_dir(follow_symlinks=False):
                    if _holds(patterns, here):
                        walk(entry.path, here)
                    else:
                        found.append("/".join(here) + "/")
                elif not _owns(patterns, here):
                    found.append("/".join(here))

    walk(str(folder), ())
    return found


def _ours(folder: Path) -> bool:
    """Everything in `folder` is covered by its marker (a folder killed before its marker was written is empty)."""
    return not foreign(folder, owned_by_marker(folder) or ())


def remove_temporaries(folder: Path) -> None:
    """Remove the temporaries (.NAME.xxxxxxxx) a killed amarlc left beside the files the marker of `folder` lists."""
    patterns = owned_by_marker(folder) or ()
    for here, _, names in os.walk(folder):
        parts = Path(here).relative_to(folder).parts
        for name in names:
            temporary = _TEMPORARY.fullmatch(name)
            if temporary and _owns(patterns, (*parts, temporary[1])):
                os.unlink(os.path.join(here, name))


# --- where amarlc may write ------------------------------------------------------------------------


def _refused(message: str, hint: str, code: str = "E0003") -> AmarlcError:
    return AmarlcError(Diagnostic(message, None, hint=hint, code=code))


def _unwritable(out: Path, exc: OSError) -> AmarlcError:
    return _refused(f"cannot write '{out}': {exc.strerror or exc}", "choose an -o where you can write", "E0006")


def _absolute(path: str | Path) -> Path:
    return Path(os.path.abspath(path))


def _within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _check_place(out: Path, what: str = "folders") -> None:
    """Refuse a path amarlc cannot create `what` at (through a file, /proc, /sys, a read-only place), or an
    output folder holding the current folder, before any work."""
    path = _absolute(out)
    if what == "folders":
        try:
            cwd = _absolute(Path.cwd())
        except OSError:  # the current folder was removed: it cannot be inside the output
            cwd = None
        if path == path.parent or (cwd is not None and _within(cwd, path)):
            raise _refused(f"the output folder '{out}' is (or holds) the current folder",
                           "choose an -o that is neither the folder you work in nor one above it")
    nearest = path.parent
    while not os.path.lexists(nearest):
        nearest = nearest.parent
    if not nearest.is_dir():
        kind = "a file" if nearest.is_file() else "a broken link"
        raise _refused(f"'{nearest}' is {kind}, not a folder, so '{out}' cannot be made", "choose another -o",
                       "E0006")
    try:  # a real attempt: permissions, read-only file systems and /proc answer differently for root
        if what == "folders":
            os.rmdir(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=nearest))
        else:
            fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", dir=nearest)
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise _refused(f"amarlc cannot create {what} in '{nearest}' ({exc.strerror or exc}), so '{out}' cannot be "
                       "made", "choose another -o, in a folder you can write to", "E0006") from None


def _check(out: Path, inputs: Sequence[str | Path]) -> None:
    """Refuse an output folder that holds an input of the run, or anything its marker does not list."""
    path = _absolute(out)
    real = Path(os.path.realpath(path))
    for given in inputs:
        if _within(_absolute(given), path) or _within(Path(os.path.realpath(given)), real):
            raise _refused(f"the output folder '{out}' holds '{given}', an input of this run",
                           "amarlc replaces its output folder: choose an -o that holds none of the run's files")
    if not os.path.lexists(path):
        return
    if not path.is_dir():
        raise _refused(f"output path '{out}' exists and is not a folder", "choose another -o")
    try:
        if not any(path.iterdir()):
            return
        patterns = owned_by_marker(path)
        found = foreign(path, patterns) if patterns is not None else []
    except OSError as exc:
        raise _unwritable(out, exc) from None
    if patterns is None and (path / MARKER).exists():
        raise _refused(f"output folder '{out}' was written by an older amarlc, whose marker does not list the files "
                       "it wrote", "delete the folder yourself if nothing in it is yours, or choose another -o")
    if patterns is None:
        raise _refused(f"output folder '{out}' exists and was not written by amarlc",
                       "choose another -o, or empty that folder first")
    if found:
        more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
        raise _refused(f"the output folder '{out}' holds '{found[0]}', which amarlc did not write{more}",
                       "amarlc replaces only the files it wrote: move it out of the folder, or choose another -o")


def check_destination(out: Path, inputs: Iterable[str | Path] = ()) -> None:
    """Refuse, before any work, an output folder amarlc may not replace: one it cannot create, one holding the
    current folder or an input of the run (`inputs`: every file the run reads), or one holding anything its
    marker does not list. First cleans what killed runs left beside it, restoring the previous output when a
    kill fell between write_folder's two renames."""
    _check_place(out)
    path = _absolute(out)
    if path.parent.is_dir():
        with locked(path.parent):
            _recover(path)
            _check(out, tuple(inputs))
    else:
        _check(out, tuple(inputs))


def check_file_destination(path: Path, signature: bytes, kind: str) -> None:
    """Refuse to replace a file that is not one amarlc writes (it starts with `signature`), or to write where no
    file can be made."""
    _check_place(path, "files")
    if os.path.lexists(path):
        if not Path(path).is_file():
            raise _refused(f"'{path}' exists and is not a file", "choose another name")
        with open(path, "rb") as f:
            if f.read(len(signature)) != signature:
                raise _refused(f"'{path}' exists and is not a {kind}",
                               f"amarlc replaces only a {kind}: choose another name")


# --- writing ---------------------------------------------------------------------------------------


@contextmanager
def locked(folder: Path, wait: bool = True) -> Iterator[None]:
    """Hold an advisory lock on `folder` (the system releases it when the process ends, killed or not);
    BlockingIOError when `wait` is False and another process holds it. Where the file system has no locks,
    nothing is locked."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        fd = None
    try:
        if fd is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except BlockingIOError:
                raise
            except OSError:
                pass
        yield
    finally:
        if fd is not None:
            os.close(fd)


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _fsync_folder(folder: Path) -> None:
    """Flush a folder's entries (its renames) to disk, where the file system can."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot flush a folder; the files themselves are flushed
        pass
    finally:
        os.close(fd)


def _write(path: Path, data: bytes | str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies
    with os.fdopen(fd, "wb") as f:
        f.write(data.encode("utf-8") if isinstance(data, str) else data)
        f.flush()
        os.fsync(f.fileno())


def _remove(folder: Path) -> None:
    """Remove an amarlc folder, its marker last: killed halfway, what is left is still recognisably amarlc's."""
    with os.scandir(folder) as entries:
        for entry in list(entries):
            if entry.name == MARKER:
                continue
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
    if os.path.lexists(folder / MARKER):
        os.unlink(folder / MARKER)
    os.rmdir(folder)


def _recover(out: Path) -> None:
    """Clean the hidden folders killed runs left beside `out` (only those whose contents their marker covers),
    after moving the previous output back to `out` when a kill fell between the two renames."""
    try:
        with os.scandir(out.parent) as entries:
            names = sorted(e.name for e in entries if e.is_dir(follow_symlinks=False))
    except OSError:
        return
    olds = [out.parent / n for n in names if n.startswith(f".{out.name}.old-")]
    tmps = [out.parent / n for n in names if n.startswith(f".{out.name}.tmp-")]
    for old in olds:
        previous = old / "previous"
        try:
            if not os.path.lexists(out) and previous.is_dir() and not previous.is_symlink() and _ours(previous):
                os.rename(previous, out)
            inside = os.listdir(old)
            if inside == ["previous"] and _ours(previous):
                _remove(previous)
                inside = []
            if not inside:
                os.rmdir(old)
        except OSError:  # what cannot be cleaned stays; the check that follows says what is in the way
            pass
    for tmp in tmps:
        try:
            if _ours(tmp):
                _remove(tmp)
        except OSError:
            pass


def write_folder(out: Path, files: Mapping[str, bytes | str], inputs: Iterable[str | Path] = (),
                 owned: Sequence[str] | None = None) -> None:
    """Write `files` (by relative path) into a hidden sibling of `out`, flushed to disk, then swap it in place
    of `out`: killed at any moment, `out` is the previous output or the new one, whole. Refused as
    check_destination refuses. `owned`: what the marker lists (default: the files)."""
    owned = tuple(sorted(files)) if owned is None else tuple(owned)
    _check_place(out)
    path = _absolute(out)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _unwritable(out, exc) from None
    with locked(path.parent):
        _recover(path)
        _check(out, tuple(inputs))
        try:
            _swap(path, files, owned)
        except OSError as exc:
            raise _unwritable(out, exc) from None


def _swap(out: Path, files: Mapping[str, bytes | str], owned: Sequence[str]) -> None:
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        _write(tmp / MARKER, marker_text(owned))  # first: a killed write leaves a folder known to be amarlc's
        folders = {tmp}
        for rel, data in sorted(files.items()):
            target = tmp / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            folders.update(p for p in target.parents if _within(p, tmp))
            _write(target, data)
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp's 0700 would hide the output from other users
        for folder in sorted(folders, key=lambda p: len(p.parts), reverse=True):
            _fsync_folder(folder)
        if not os.path.lexists(out):
            os.rename(tmp, out)
            _fsync_folder(out.parent)
            return
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        try:
            os.rename(out, old / "previous")
        except BaseException:
            os.rmdir(old)
            raise
        try:
            os.rename(tmp, out)
        except BaseException:
            os.rename(old / "previous", out)
            raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _fsync_folder(out.parent)
    try:
        _remove(old / "previous")
        os.rmdir(old)
    except OSError:  # the new output is in place; the next run removes the old one
        pass


def write_atomic(path: Path, data: bytes | str | Callable[[BinaryIO], None]) -> None:
    """Write one file whole or not at all: a temporary beside `path` (`.NAME.xxxxxxxx`, which the next run of
    a folder's owner removes), flushed to disk, renamed over `path`, the folder flushed. `data`: the bytes (or a
    text, as UTF-8), or a function that writes them into the open temporary (what `write_npz` passes: a large file
    streamed to disk instead of built in memory first)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp's 0600 would hide run files from other users
        with os.fdopen(fd, "wb") as f:
            if callable(data):
                data(f)
            else:
                f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)


def write_at(path: Path, offset: int, data: bytes) -> None:
    """`data` into `path` from byte `offset` (the bytes before it kept), the file cut after it, flushed to disk: a
    file extended in place (a run's checkpointed metrics), where write_atomic would rewrite it whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "r+b" if path.exists() else "wb") as f:
        f.seek(offset)
        f.write(data)
        f.truncate()
        f.flush()
        os.fsync(f.fileno())


def npz_bytes(arrays: dict, compress: bool = True, level: int | None = None) -> bytes:
    """An .npz with fixed timestamps, so the same arrays give the same bytes (stored uncompressed
    when `compress` is False: checkpoints are written often and read once); `level`: zlib's (1-9;
    None, its default: 6)."""
    import io

    buf = io.BytesIO()
    _write_npz(buf, arrays, compress, level)
    return buf.getvalue()


def write_npz(path: Path, arrays: dict, compress: bool = True, level: int | None = None) -> None:
    """`npz_bytes(arrays, compress, level)` written atomically (`write_atomic`), the same bytes, streamed into the
    file: each array's bytes go from the array through the zip's checksum (and zlib) to the file once, where
    building the npz in memory first copied every byte three more times (a run's large tables: issue 26)."""
    write_atomic(path, lambda f: _write_npz(f, arrays, compress, level))


def _write_npz(f: BinaryIO, arrays: dict, compress: bool, level: int | None) -> None:
    import zipfile

    import numpy as np

    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(f, "w", compression=method) as zf:
        for name in sorted(arrays):
            a = np.asarray(arrays[name])
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            header = _npy_header(a)
            if header is None:  # what np.save writes, built whole
                zf.writestr(info, io_bytes(a), compresslevel=level if compress else None)
                continue
            if compress:  # what writestr's `compresslevel` sets (Python 3.13 also names it `compress_level`)
                info._compresslevel = level
            # the size known before the entry opens, as writestr knows it (it decides the zip64 fields alike): the
            # same bytes as writestr's, the array's own memory written without a copy
            info.file_size = len(header) + a.nbytes
            with zf.open(info, "w") as dst:
                dst.write(header)
                if a.size:
                    dst.write(a.reshape(-1).view(np.uint8).data)


def _npy_header(a) -> bytes | None:
    """The .npy header np.save writes before a C-ordered array's bytes (format 1.0), or None where np.save would
    write otherwise (Fortran order, objects, a header needing format 2.0): those arrays take np.save's own path."""
    import io

    import numpy as np

    fmt = np.lib.format
    # `_legacy` (numpy's built-in dtypes) is private: where a numpy lacks it, every array takes np.save's path
    if a.dtype.hasobject or not getattr(type(a.dtype), "_legacy", False) or not a.flags.c_contiguous \
            or a.dtype.itemsize == 0:
        return None
    d = fmt.header_data_from_array_1_0(a)
    if d["fortran_order"]:
        return None
    buf = io.BytesIO()
    try:
        fmt.write_array_header_1_0(buf, d)
    except ValueError:  # too long for format 1.0
        return None
    return buf.getvalue()


def io_bytes(a) -> bytes:
    """`a` as np.save writes it (an .npy file's bytes)."""
    import io

    import numpy as np

    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, allow_pickle=False)
    return buf.getvalue()
