"""Start ROS 2 nodes as child processes (``python -m <module> --ros-args ...``) and stop them.

Used by the launchers and by the multi-node tests (a child still running when the parent's
interpreter exits is stopped at exit). Every child runs with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the caller's environment set it, inherits
``ROS_DOMAIN_ID``, runs in its own process group, and is stopped with SIGINT, then SIGTERM,
then SIGKILL, so nothing is left behind.
"""
from __future__ import annotations

import atexit
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path


def ros_env(extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("PYTHONUNBUFFERED", "1")
    if "AMENT_PREFIX_PATH" not in env:
        env["AMENT_PREFIX_PATH"] = sys.prefix
    if extra:
        env.update({k: str(v) for k, v in extra.items()})
    return env


def _param_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_param_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


class NodeProcess:
    """One node in a child process; its stdout and stderr go to ``log_path`` and are kept."""

    def __init__(self, module: str, params: dict | None = None, *, name: str | None = None,
                 log_path: str | Path | None = None, env: dict | None = None, args=(),
                 params_file: str | Path | None = None):
        self.module = module
        self.name = name or module.rsplit(".", 1)[-1]
        cmd = [sys.executable, "-m", module, *args, "--ros-args"]
        if params_file:  # first: the -p overrides after it take precedence
            cmd += ["--params-file", str(params_file)]
        for k, v in (params or {}).items():
            cmd += ["-p", f"{k}:={_param_value(v)}"]
        self.cmd = cmd
        self.log_path = Path(log_path) if log_path else None
        self._lines: list[str] = []
        self._lock = threading.Lock()
        self._ended = False
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=ros_env(env), text=True,
                                     start_new_session=True, bufsize=1)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        atexit.register(self.stop)  # a launcher that dies still takes its children down

    def _read(self):
        f = open(self.log_path, "w") if self.log_path else None
        try:
            for line in self.proc.stdout:
                if "nanobind" in line or "leaked" in line:
                    continue  # interpreter-exit noise of the bindings
                with self._lock:
                    self._lines.append(line)
                if f:
                    f.write(line)
                    f.flush()
        finally:
            if f:
                f.close()

    @property
    def output(self) -> str:
        with self._lock:
            return "".join(self._lines)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait_for_output(self, text: str, timeout: float = 30.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in self.output:
                return True
            if not self.alive():
                time.sleep(0.1)
                return text in self.output
            time.sleep(0.05)
        return False

    def wait(self, timeout: float | None = None) -> int:
        rc = self.proc.wait(timeout)
        self._reader.join(timeout=5)
        return rc

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (clean shutdown with summary), then SIGTERM, then SIGKILL of the group. How the
        child ended is appended to its output as a last line (a child that had already exited,
        or needed more than SIGINT, says so: a missing summary is then explained)."""
        if self.alive():
            how = "did not exit"
            for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
                try:
                    os.killpg(self.proc.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    self.proc.wait(wait)
                    how = f"stopped by {signal.Signals(sig).name}"
                    break
                except subprocess.TimeoutExpired:
                    continue
            self._note_end(f"{how} (exit status {self.proc.returncode})")
        else:
            try:  # children of a finished leader
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            self._note_end(f"had exited by itself before stop (exit status {self.proc.returncode})")
        self._reader.join(timeout=5)
        return self.proc.returncode

    def _note_end(self, how: str):
        self._reader.join(timeout=5)  # the child's own last lines first
        with self._lock:
            if not self._ended:
                self._lines.append(f"[processes] {self.name} {how}\n")
                self._ended = True
