"""Writing files so that a reader sees the old file or the whole new one, never half of one."""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
import stat
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path


def regular_file_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be read as a file (missing, a directory, a device, a FIFO...), or None if it can.

    Stats without opening, so a FIFO (which would block) or ``/dev/zero`` (endless) is refused at once.
    """

    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        return f"cannot be read ({type(exc).__name__}: {exc.strerror or exc})"
    if not stat.S_ISREG(mode):
        kind = (
            "a directory"
            if stat.S_ISDIR(mode)
            else "a FIFO"
            if stat.S_ISFIFO(mode)
            else "a socket"
            if stat.S_ISSOCK(mode)
            else "a device"
            if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "not a plain file"
        )
        return f"is {kind}, not a regular file"
    return None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed onto ``path`` when the block succeeds.

    The temp file is removed if the block fails, and the result gets the
    permissions a plain ``open(path, "w")`` would (0666 less the umask), not
    ``mkstemp``'s 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{_host()}-{os.getpid()}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _host() -> str:
    """This host's name as a temporary's name carries it (with the writer's pid), so a sweep can tell a dead
    writer's."""

    return re.sub(r"[^A-Za-z0-9]", "_", socket.gethostname()) or "host"


STALE_FOREIGN_S = 24 * 3600  # a temporary of another host (a shared filesystem) is stale after a day


def sweep_stale_temporaries(root: str | os.PathLike) -> list[Path]:
    """Remove the temporaries :func:`atomic_path` left under ``root`` when its writer was killed; returns them.

    A temporary is stale when its writer, named in it, is a process of this host that is gone, or (a
    temporary of another host, or one named before writers were) when it is older than a day; a live
    writer's is never touched.
    """

    pattern = re.compile(r"^\..+\.(?P<host>[^.]+)-(?P<pid>\d+)\.[^.]+\.tmp$")
    host, removed = _host(), []
    for tmp in Path(root).rglob(".*.tmp"):
        match = pattern.match(tmp.name)
        try:
            if match and match["host"] == host:
                stale = not _pid_alive(int(match["pid"]))
            else:
                stale = time.time() - tmp.stat().st_mtime > STALE_FOREIGN_S
            if stale and tmp.is_file():
                tmp.unlink()
                removed.append(tmp)
        except OSError:  # gone meanwhile, or not ours to remove
            continue
    return removed


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json_atomic(path: str | os.PathLike, payload: dict) -> None:
    """``payload`` as indented, key-sorted JSON, written atomically."""
    write_text_atomic(path, json.dumps(payload, indent=1, sort_keys=True))
