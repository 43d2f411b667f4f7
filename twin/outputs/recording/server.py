"""The writer server: a small process, spawned once per twin process, from which every
recording's writer process is forked.

A writer forked from the twin process itself shares every page of the twin's memory with it
until one of them writes the page: the loop then takes a copy-on-write fault (3.5 us a page
here) for every page it touches first, about 1,900 in the paper scenario, plus the fork of a
process of several hundred MB. Measured on this machine: the loop beside an idle fork of its
own process runs 1.2-3.7 % slower (1.9 % in the median of 12 runs of 12-15 pairs), beside
an idle process that is not its fork 0.0 % (`bench/recording.py`). A spawned writer shares
nothing, but an interpreter takes 0.3 s to import its way to the first block, longer than
the loop's first ten blocks.

So the server is spawned once (`start`, which the CLI calls first thing, so that it boots
while the twin imports MuJoCo), imports the writer's modules and finds the run's software
versions (`twin.outputs.recording.writer.versions`, 9-18 ms), then waits on a socket. For each
recording (`fork_writer`) it is sent the writer's descriptors (the pipe, the file, the
counter of blocks written) and its arguments, and forks: the writer process is a copy of the
server (numpy, msgspec, mcap), not of the twin. The server ends when the twin process does
(its end of the socket closes); a writer it forked goes on until its own pipe closes, and
finishes its file (`twin.outputs.recording.writer._serve`).
"""

from __future__ import annotations

import functools
import importlib
import os
import pickle
import signal
import socket
import struct
import sys
import threading
from collections.abc import Callable
from typing import Any

from twin.outputs.recording.schema import RecordingError

#: A request: its length, then the pickled arguments; the descriptors ride with the first
#: bytes (SCM_RIGHTS). The answer: the writer's process id.
_LENGTH = struct.Struct("<Q")
_PID = struct.Struct("<q")
_MAX_FDS = 8
#: What the server preloads and forks into, named as multiprocessing's forkserver names its
#: preload modules: the writer's `versions()` is found once, its `serve_forked(fds, request,
#: versions)` runs in each fork. The writer uses this server; the server imports it by name in
#: its own process only.
PRELOAD = "twin.outputs.recording.writer"


class _Server:
    """This process's end of the socket to its writer server, and the server's pid (spawned
    with `os.posix_spawn`; it closes whatever it inherited but stdio and its socket)."""

    def __init__(self) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        code = "import sys; sys.path[:] = sys.argv[2:]; " \
               "from twin.outputs.recording.server import main; main(int(sys.argv[1]))"  # fmt: skip
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        theirs.set_inheritable(True)
        try:
            # stdin and stdout /dev/null: a caller that reads this process's output until it
            # closes must not wait for the server; stderr inherited, for a traceback
            self.pid = os.posix_spawn(
                sys.executable, [sys.executable, "-c", code, str(theirs.fileno()), *sys.path],
                env, file_actions=[(os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0),
                                   (os.POSIX_SPAWN_OPEN, 1, os.devnull, os.O_WRONLY, 0)],
            )  # fmt: skip
        finally:
            theirs.close()
        self.sock = ours
        self.owner = os.getpid()
        self.returncode: int | None = None
        #: Requests sent, and the answers (writer pids) read so far, in the order sent.
        self._asked = 0
        self._pids: list[int] = []

    def alive(self) -> bool:
        """Whether the server still runs (reaped once it has ended)."""
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode is None

    def close(self) -> None:
        """The socket closed (the server then ends) and the server reaped."""
        self.sock.close()
        if self.returncode is None:
            self.returncode = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])

    def fork_writer(self, fds: list[int], request: tuple[Any, ...]) -> int:
        """The request sent (its descriptors in flight with it, so the caller may close its
        own): its ticket for `answer`."""
        payload = pickle.dumps(request, protocol=5)
        try:
            socket.send_fds(self.sock, [_LENGTH.pack(len(payload)) + payload], fds)
        except OSError as exc:
            raise _Gone(str(exc)) from exc
        self._asked += 1
        return self._asked - 1

    @property
    def answered_any(self) -> bool:
        """Whether the server has answered a request (it has booted)."""
        return bool(self._pids)

    def answer(self, ticket: int) -> int:
        """The process id the server answered to request `ticket` (answers are read in the
        order the requests were sent; this waits for the server to have booted)."""
        while len(self._pids) <= ticket:
            try:
                answer = self.sock.recv(_PID.size, socket.MSG_WAITALL)
            except OSError as exc:
                raise _Gone(str(exc)) from exc
            if len(answer) < _PID.size:
                raise _Gone("it closed the socket")
            self._pids.append(int(_PID.unpack(answer)[0]))
        return self._pids[ticket]


class _Gone(Exception):
    """The server ended (killed, or it failed to start: its traceback is on stderr)."""


_server: _Server | None = None
_lock = threading.Lock()


def start() -> None:
    """Spawn this process's writer server if it has none running (returns at once; the
    first `fork_writer` waits for it to be ready). A forked child of a twin process gets a
    server of its own: the socket it inherited is its parent's."""
    global _server
    with _lock:
        if _server is not None and _server.owner != os.getpid():
            _server.sock.close()  # this process's copy; the parent's stays open
            _server = None
        if _server is not None and not _server.alive():
            _server.close()
            _server = None
        if _server is None:
            _server = _Server()


def stop() -> None:
    """End this process's writer server, if it runs (its socket closed, it reaped); the next
    recording spawns a fresh one. Writers already forked finish their files."""
    global _server
    with _lock:
        if _server is not None and _server.owner == os.getpid():
            _server.close()
        _server = None


def fork_writer(fds: list[int], request: tuple[Any, ...]) -> Callable[[], int]:
    """A writer process forked from the server, given copies of `fds` (the server sends
    them on to it as its descriptors) and `request` (`twin.outputs.recording.writer.serve_forked`'s
    arguments). What is returned gives the writer's process id when called. To a server's
    first request that is the answer, read then: the server may still be booting (0.3-0.5 s
    from `start`, which the run would otherwise wait for before its first sample). A server
    that has answered before answers at once (a few ms), and is asked here, so that one that
    has gone since (killed) is found out and replaced, once."""
    for attempt in (1, 2):
        start()
        with _lock:
            server = _server
            assert server is not None
            try:
                booted = server.answered_any
                ticket = server.fork_writer(fds, request)
                if booted:
                    server.answer(ticket)
                return functools.partial(_answered, server, ticket)
            except _Gone as exc:
                server.close()
                if attempt == 2:
                    raise _ended(server, exc) from exc
    raise AssertionError("unreachable")


def _answered(server: _Server, ticket: int) -> int:
    with _lock:
        try:
            return server.answer(ticket)
        except _Gone as exc:
            raise _ended(server, exc) from exc


def _ended(server: _Server, exc: _Gone) -> RecordingError:
    if server.returncode is None:
        server.alive()
    return RecordingError(f"the recording's writer server ended ({exc}; exit code "
                          f"{server.returncode}): see the error above")  # fmt: skip


def _receive(sock: socket.socket) -> tuple[bytes, list[int]] | None:
    """One request (None once the twin process has closed its end: a twin process that
    never read the answer to its last request resets the socket as it closes it)."""
    try:
        return _request(sock)
    except ConnectionResetError:
        return None


def _request(sock: socket.socket) -> tuple[bytes, list[int]] | None:
    data, fds, _, _ = socket.recv_fds(sock, 1 << 16, _MAX_FDS)
    if not data:
        return None
    while len(data) < _LENGTH.size:
        more = sock.recv(_LENGTH.size - len(data))
        if not more:
            return None
        data += more
    size = _LENGTH.unpack_from(data)[0]
    payload = bytearray(data[_LENGTH.size :])
    while len(payload) < size:
        more = sock.recv(size - len(payload))
        if not more:
            return None
        payload += more
    return bytes(payload), fds


def main(fd: int) -> None:
    """The server process: the writer's modules imported and the versions found once, then
    one forked writer per request until the twin process closes its end of the socket."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the twin process stops its runs
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    from twin.outputs.outdir import release_inherited

    release_inherited((fd,))  # a descriptor a library of the twin left inheritable
    sock = socket.socket(fileno=fd)
    writer = importlib.import_module(PRELOAD)
    versions = writer.versions()  # before SIGCHLD is ignored: it waits for git
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # the kernel reaps the writers
    while True:
        received = _receive(sock)
        if received is None:
            return
        payload, fds = received
        pid = os.fork()
        if pid == 0:  # the writer
            code = 0
            try:
                sock.close()
                signal.signal(signal.SIGCHLD, signal.SIG_DFL)
                writer.serve_forked(fds, pickle.loads(payload), versions)
            except BaseException:
                import traceback

                traceback.print_exc()
                code = 1
            finally:
                os._exit(code)
        for descriptor in fds:
            os.close(descriptor)
        try:
            sock.sendall(_PID.pack(pid))
        except OSError:  # the twin process has gone since it asked
            return
