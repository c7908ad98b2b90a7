"""Run the bench's console scripts (`lerobot-train`, `lerobot-eval`, `lerobot-focal-record-sim`) from a
fork of an interpreter that has imported torch and LeRobot once, instead of a fresh interpreter per
command that imports them again. Opt-in: `run_logged` uses it only where `LEROBOT_FOCAL_FORK_SERVER=1`
(the test suite sets it); a user's benchmark starts every command as a true subprocess.

    run_logged --request (argv, cwd, log)--> server (imported torch and LeRobot; no threads, no GL)
                                             `- os.fork() -> child: stdout/stderr to the log, cwd,
                                                sys.argv; calls the console script's entry point
    run_logged <--------- the child's pid, then its exit status (as `subprocess.run`'s returncode)

What makes the child behave as the subprocess would:
- The server runs under exactly the environment the command gets (a server per environment), so
  variables read at import (`HF_HUB_OFFLINE`, `MUJOCO_GL`, ...) have the values the command sees.
- It is forked only from a server with no threads but the allocator's (`FORK_SAFE_THREADS`) and that
  never ran a computation: torch's thread pools, MuJoCo and its EGL contexts are created in the child.
  The project's own modules (the plugin, the envs, which set variables when imported) are not preloaded.
- The child ends through the interpreter's normal exit (`sys.exit(entry_point())`, as a console script
  does): an exception prints its traceback to the log and exits 1, atexit handlers and buffers run.
- What the server printed while importing goes at the top of each command's log, as it would have.
- stdin is /dev/null (no stage reads it); the process is a child of the server, in the bench's process
  group, so a signal to the group (Ctrl-C, `killpg`, SLURM's) reaches it as it reaches a subprocess.
"""

import contextlib
import importlib.metadata
import json
import os
import select
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

ENV_FLAG = "LEROBOT_FOCAL_FORK_SERVER"
PRELOAD = ("torch", "lerobot.scripts.lerobot_train", "lerobot.scripts.lerobot_eval")
# pyarrow's jemalloc background thread: jemalloc's fork handlers keep a forked child consistent.
FORK_SAFE_THREADS = frozenset({"jemalloc_bg_thd"})


def entry_point(cmd: list[str]) -> importlib.metadata.EntryPoint | None:
    """The console-script entry point `cmd[0]` runs, when it is a script of this interpreter's
    environment (beside `sys.executable`); None otherwise (then it runs as a subprocess)."""
    script = Path(cmd[0])
    if script.parent != Path(sys.executable).parent:
        return None
    found = importlib.metadata.entry_points(group="console_scripts", name=script.name)
    return next(iter(found), None)


class _Server:
    def __init__(self, env: dict[str, str]):
        self.owner = os.getpid()
        self.env = env
        self.proc = subprocess.Popen(
            # By its path, so that the server imports none of the project's modules (-P: nor its folder).
            [sys.executable, "-P", __file__],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            cwd="/",
            bufsize=0,  # unbuffered replies, for `select` to see each
        )
        self.ready = json.loads(self.proc.stdout.readline() or b'{"ready": false}')["ready"]

    def run(self, cmd: list[str], log: Path, stderr: Path | None, timeout: float | None) -> int:
        request = {"argv": cmd, "cwd": os.getcwd(), "log": str(log.resolve())}
        if stderr is not None:
            request["stderr"] = str(stderr.resolve())
        data = json.dumps(request).encode() + b"\n"
        while data:
            data = data[self.proc.stdin.write(data) :]
        pid = None
        try:
            started = self.proc.stdout.readline()
            pid = json.loads(started)["pid"] if started else None
            if pid is not None and timeout is not None:
                ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
                if not ready:
                    raise subprocess.TimeoutExpired(cmd, timeout)
            ended = self.proc.stdout.readline()
            if not ended:
                raise OSError("the fork server ended before the command")
            pid = None
            return json.loads(ended)["code"]
        finally:
            if pid is not None:  # interrupted or timed out: end the command, as subprocess.run does
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, 9)
                self.proc.stdout.readline()  # its exit status: the server is ready for the next

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.proc.stdin.close()


_servers: dict[tuple, _Server] = {}  # by environment, the most recently used last
_MAX_SERVERS = 2  # per process
_lock = threading.Lock()


def run_forked(
    cmd: list[str],
    log: Path,
    env: dict[str, str],
    *,
    stderr: Path | None = None,
    timeout: float | None = None,
) -> int | None:
    """Run `cmd` from a preloaded fork with its output appended to `log` (its stderr to `stderr`, if
    given); its exit code (negative: the signal that ended it), or None when it cannot run that way (not
    opted in, not one of this environment's console scripts, or a server that is not safe to fork): then
    run it as a subprocess. Past `timeout` seconds the command is killed and `subprocess.TimeoutExpired`
    raised."""
    if os.environ.get(ENV_FLAG) != "1" or entry_point(cmd) is None:
        return None
    key = tuple(sorted(env.items()))
    with _lock:
        for other in [k for k, s in _servers.items() if s.owner != os.getpid()]:
            del _servers[other]  # a forked caller's: its parent's server, not this process's
        server = _servers.pop(key, None)
        if server is None or server.proc.poll() is not None:
            server = _Server(env)
        _servers[key] = server
        while len(_servers) > _MAX_SERVERS:
            _servers.pop(next(iter(_servers))).close()
        if not server.ready:
            return None
        return server.run(cmd, log, stderr, timeout)


def _threads_other_than_main() -> list[str]:
    names = []
    for task in os.listdir("/proc/self/task"):
        if int(task) != os.getpid():
            names.append(Path(f"/proc/self/task/{task}/comm").read_text().strip())
    return [n for n in names if n not in FORK_SAFE_THREADS]


def serve():
    """The server's loop (in its own interpreter, started by `_Server`): returns, in each forked child,
    the console script's entry point for `sys.exit` to call, and in the server, when its caller is gone,
    a function returning 0."""
    requests = os.fdopen(os.dup(0), "rb")
    replies = os.fdopen(os.dup(1), "wb")
    # What importing prints goes to a file, copied into every command's log.
    with tempfile.TemporaryFile() as printed:
        os.dup2(printed.fileno(), 1)
        os.dup2(printed.fileno(), 2)
        ok = True
        try:
            for module in PRELOAD:
                __import__(module)
        except Exception:  # noqa: BLE001 - any failure: the caller runs subprocesses instead
            ok = False
        sys.stdout.flush()
        sys.stderr.flush()
        printed.seek(0)
        preamble = printed.read()
    ok = ok and threading.active_count() == 1 and not _threads_other_than_main()
    devnull = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(devnull, fd)
    replies.write(json.dumps({"ready": ok}).encode() + b"\n")
    replies.flush()
    for line in requests if ok else ():
        request = json.loads(line)
        pid = os.fork()
        if pid == 0:
            requests.close()
            replies.close()
            return _child(request, preamble, devnull)
        replies.write(json.dumps({"pid": pid}).encode() + b"\n")
        replies.flush()
        _, status = os.waitpid(pid, 0)
        replies.write(json.dumps({"code": os.waitstatus_to_exitcode(status)}).encode() + b"\n")
        replies.flush()
    return lambda: 0


def _child(request: dict, preamble: bytes, devnull: int):
    for fd, path in ((1, request["log"]), (2, request.get("stderr", request["log"]))):
        opened = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        os.dup2(opened, fd)
        os.close(opened)
    os.dup2(devnull, 0)
    os.close(devnull)
    os.write(2, preamble)
    os.chdir(request["cwd"])
    argv = request["argv"]
    sys.argv = list(argv)
    sys.path.insert(0, str(Path(argv[0]).parent))  # a script's folder leads sys.path
    found = entry_point(argv)
    assert found is not None  # the caller checked
    return found.load()


if __name__ == "__main__":
    sys.exit(serve()())
