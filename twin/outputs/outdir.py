"""Output directories that never lose or mix a result.

`OutputDir(path, command, identity)` claims a directory for one command (`twin run`,
`twin sweep`, `twin study`):

- **Fresh or its own.** The directory must be new, empty, or made earlier by the same command
  with a compatible identity (a sweep: the same spec, by its hash; a study: the same study);
  anything else is refused (`ConfigError`, exit 2) unless `force`, which clears it first. A path
  that is a file, the file-system root, the home directory or the working directory (or one
  above it) is refused even with `force`.
- **One process at a time.** A lock (`fcntl.flock` on `.nipstwin.lock`, released by the kernel
  when the process dies, even by SIGKILL) makes a second process into the same directory fail
  at once, naming the holder's pid.
- **Complete files only.** Outputs are written into a staging folder inside the directory
  (`.staging-<pid>/`) and renamed into place when the command ends (`publish`), each rename
  atomic: a complete file is never replaced by a partial one. Files of the directory's previous
  run that this one did not write are removed then, so the directory always holds one run. A
  process killed mid-run leaves its staging folder (with its recording so far) beside the
  previous complete outputs; the next command into the directory names it and keeps it.

The marker `.nipstwin.json` records the command, its identity and the files it published.
"""

from __future__ import annotations

import fcntl
import gc
import json
import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

from twin.core.errors import ConfigError

MARKER = ".nipstwin.json"
LOCK = ".nipstwin.lock"
STAGING_PREFIX = ".staging-"


def _protected(path: Path) -> bool:
    """Paths that `--force` must never clear."""
    resolved = path.resolve()
    cwd = Path.cwd().resolve()
    return (
        resolved == Path(resolved.anchor)
        or resolved == Path.home().resolve()
        or resolved == cwd
        or resolved in cwd.parents
    )


class OutputDir:
    """A claimed output directory (module docstring). Use as a context manager."""

    def __init__(self, path: Path, command: str, identity: dict[str, Any] | None = None,
                 force: bool = False, in_place: tuple[str, ...] = ()) -> None:  # fmt: skip
        """`in_place`: names (or folders, ending in "/") the command writes in place, not
        through the staging folder: append-only journals that a resumed command extends."""
        self.path = Path(path)
        self.in_place = in_place
        self.command = command
        self.identity = dict(identity or {})
        self.force = force
        self.staging = self.path / f"{STAGING_PREFIX}{os.getpid()}"
        self.leftovers: list[Path] = []  # staging folders of killed processes
        self._lock: IO[str] | None = None
        self._previous: dict[str, Any] = {}

    # ------------------------------------------------------------------------- claim
    def __enter__(self) -> OutputDir:
        path = self.path
        if path.is_symlink() and not path.exists():
            raise ConfigError(
                f"--out {str(path)!r} is a symbolic link to nothing ({os.readlink(path)!r}); "
                f"remove it, or choose another directory"
            )
        if path.exists() and not path.is_dir():
            raise ConfigError(f"--out {str(path)!r} is a file, not a directory")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out {str(path)!r} cannot be created: {exc.strerror}") from exc
        self._take_lock()
        try:
            self._check_owner()
            # Marked as this command's before anything is written: whatever stops it later (a
            # full disk, a kill), the same command may run into the directory again.
            self._write_marker({**self._marker(), "files": self._previous.get("files", [])})
            self.leftovers = sorted(
                p for p in path.glob(f"{STAGING_PREFIX}*") if p != self.staging and p.is_dir()
            )
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging.mkdir()
        except BaseException:
            self._release()
            raise
        return self

    def _take_lock(self) -> None:
        lock_path = self.path / LOCK
        try:
            handle = lock_path.open("a+", encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"--out {str(self.path)!r} is not writable: {exc.strerror}") from exc
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            handle.close()
            raise ConfigError(
                f"--out {str(self.path)!r} is in use by another twin process (pid {holder}, "
                f"lock {str(lock_path)!r}); wait for it or choose another directory"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        self._lock = handle

    def _release(self) -> None:
        if self._lock is not None:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def _ours(self, name: str) -> bool:
        return name in (MARKER, LOCK) or name.startswith(STAGING_PREFIX)

    def _check_owner(self) -> None:
        path = self.path
        foreign = sorted(p.name for p in path.iterdir() if not self._ours(p.name))
        marker = path / MARKER
        previous: dict[str, Any] = {}
        if marker.is_file():
            try:
                previous = json.loads(marker.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                previous = {}
        same = previous.get("command") == self.command and all(
            previous.get("identity", {}).get(k) == v for k, v in self.identity.items()
        )
        if (foreign or previous) and not same:
            if not self.force:
                owner = (
                    f"made by `twin {previous.get('command')}` {previous.get('identity', {})}"
                    if previous
                    else f"not made by the twin ({len(foreign)} entries, e.g. {foreign[:3]})"
                )
                raise ConfigError(
                    f"--out {str(path)!r} is not empty and {owner}; choose a new directory, "
                    f"or pass --force to clear it first"
                )
            if _protected(path):
                raise ConfigError(
                    f"--force will not clear {str(path)!r} (the root, home or working "
                    f"directory); choose a directory of its own for the outputs"
                )
            for entry in path.iterdir():
                if entry.name == LOCK:
                    continue
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
            previous = {}
        self._previous = previous

    # ---------------------------------------------------------------------- publish
    def _marker(self) -> dict[str, Any]:
        return {"command": self.command, "identity": self.identity}

    def _write_marker(self, marker: dict[str, Any]) -> None:
        """The marker, whole (a temporary name renamed into place, removed if the write
        fails); a failure is a `ConfigError` naming it."""
        tmp = self.path / f"{MARKER}.tmp"
        try:
            tmp.write_text(json.dumps(marker, indent=2, sort_keys=True) + "\n", encoding="utf-8")
            os.replace(tmp, self.path / MARKER)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise ConfigError(
                f"cannot write {str(self.path / MARKER)!r}: {exc.strerror or exc}"
            ) from exc

    def publish(self, failed: bool = False) -> list[str]:
        """Rename every file written into the staging folder into place (each atomic), remove
        the previous run's files this one did not write, record the marker. Returns the
        published names (relative to the directory). After a failure (`failed`) a file still
        being written (`*.partial`: a recording or replay not closed) is removed, not
        published."""
        if failed:
            for partial in self.staging.rglob("*.partial"):
                partial.unlink(missing_ok=True)
        names = sorted(
            str(p.relative_to(self.staging)) for p in self.staging.rglob("*") if p.is_file()
        )
        for name in names:
            target = self.path / name
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(self.staging / name, target)
        kept = set(names) | self._written_in_place()
        for old in self._previous.get("files", []):
            if old not in kept:
                (self.path / old).unlink(missing_ok=True)
        shutil.rmtree(self.staging, ignore_errors=True)
        marker = {**self._marker(), "files": sorted(kept)}
        self._write_marker(marker)
        self._previous = marker
        return names

    def _written_in_place(self) -> set[str]:
        found = set()
        for entry in self.in_place:
            if entry.endswith("/"):
                folder = self.path / entry
                if folder.is_dir():
                    found |= {str(p.relative_to(self.path)) for p in folder.rglob("*")
                              if p.is_file()}  # fmt: skip
            elif (self.path / entry).is_file():
                found.add(entry)
        return found

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: object) -> None:  # fmt: skip
        try:
            if self.staging.is_dir():
                self.publish(failed=exc is not None)  # what was written, even by a failure
        finally:
            self._release()


def twin_directory(path: Path) -> Path | None:
    """The nearest directory at or above `path` that a twin command claimed (its marker), if
    any."""
    for folder in (path, *path.parents):
        if (folder / MARKER).is_file():
            return folder
    return None


def inside(path: Path, folder: Path | None) -> bool:
    """`path` is a file in `folder` or below it (None: no folder)."""
    if folder is None:
        return False
    mine, parent = folder.resolve(), path.resolve().parent
    return parent == mine or mine in parent.parents


def check_output_file(path: Path, what: str, *, inputs: Sequence[Path] = (),
                      owned: Path | None = None, force: bool = False) -> None:  # fmt: skip
    """An output file a command may write (`what` names its option, "--junit"): a new path
    or a regular file; never one of the command's `inputs`; never inside a directory that
    another twin command claimed (a run's, a sweep's) unless `force` or it is the one this
    command claims (`owned`); never a directory, device, FIFO or socket, even with `force`.
    Refusals are `ConfigError`s naming the path, checked before anything runs."""
    shown = str(path)
    if path.is_symlink() and not path.exists():
        raise ConfigError(f"{what} {shown!r} is a symbolic link to nothing; name a file")
    if path.exists() and not path.is_file():
        kind = "a directory" if path.is_dir() else "not a regular file (a device, FIFO or socket)"
        raise ConfigError(f"{what} {shown!r} is {kind}; name a file to write")
    resolved = path.resolve()
    for source in inputs:
        if source.exists() and resolved == source.resolve():
            raise ConfigError(f"{what} {shown!r} is the file this command reads; name another file")
    parent = resolved.parent
    claimed = twin_directory(parent)
    if claimed is not None and not inside(path, owned) and not force:
        raise ConfigError(
            f"{what} {shown!r} is inside {str(claimed)!r}, the outputs of another twin "
            f"command; write it elsewhere, or pass --force to write there anyway"
        )
    existing = next((p for p in (parent, *parent.parents) if p.exists()), None)
    if existing is None or not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {shown!r} cannot be written: {str(existing)!r} is not "
                          "a directory this process may write into")  # fmt: skip


def read_journal(path: Path) -> list[dict[str, Any]]:
    """The rows of an append-only JSON-lines journal (a sweep's runs, a study's cases). A torn
    last line (a process killed while writing it) is cut off the file, so that the next row
    appended starts on a line of its own; a row that is not JSON is skipped."""
    if not path.is_file():
        return []
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        end = data.rfind(b"\n") + 1
        with path.open("r+b") as f:
            f.truncate(end)
        data = data[:end]
    rows = []
    for line in data.decode("utf-8", errors="replace").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict):
            rows.append(row)
    return rows


def release_inherited(keep: tuple[int, ...] = ()) -> None:
    """The start of a forked helper process (a figure worker, forked from the twin process;
    the recording's writer, forked from the writer server): what it inherited left to its
    parent.

    - Every descriptor but stdio and `keep` is closed, above all the output directory's lock,
      so that a helper that outlives a killed twin process never holds the directory.
    - The inherited objects are frozen (`gc.freeze`): the helper's collections would write to
      every one of them and so copy every page the two processes share. Measured with rerun
      imported, when the writer was still forked from the twin process: its page faults
      13,000 -> 2,800 (the loop beside it ran 25 % slower before); the two figure workers'
      44,500 -> 26,100 and their CPU 4.1 -> 3.3 s.
    """
    gc.freeze()
    low = 3
    for fd in sorted(k for k in keep if k >= 3):
        os.closerange(low, fd)
        low = fd + 1
    os.closerange(low, os.sysconf("SC_OPEN_MAX"))
