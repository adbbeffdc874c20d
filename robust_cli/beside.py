"""Stages of ``robust run`` run beside the others, in one forked process, one after the other.

The stages that read nothing of the scan and write only into their own sub-folder (paper
experiments, accuracy, analysis) need not wait for the scan and the reconstruction: the
single-threaded scan leaves a core idle, and the reconstruction's two processes leave gaps.
The child runs at the parent's priority (measured: at nice 10 it got next to nothing on the
machine shared with other jobs, and ran alone after the reconstruction). It reports each
stage's start, outcome, wall time and outputs (that sub-folder's new or changed files ->
SHA-256) through a pipe; the parent writes them into stages.json as they arrive (``on_report``),
so a stage's record is written when it completes, as for the stages run in turn.

A failure or Ctrl-C in the child ends its remaining stages (still pending); ``wait`` then
raises the stage's exception in the parent. A failure in the parent ends the child
(``stop``): its stage then stays pending.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

__all__ = ["Beside"]

STOP_WAIT_S = 10.0
"""How long the parent waits for the child to record an interrupted stage after forwarding a
Ctrl-C, before it ends the child (s; an assumption: CasADi and python-control return to Python
within milliseconds, a stage's files are written atomically)."""


class Beside:
    """Run ``stages`` (objects with ``name``, ``run()``, ``folder``) in a forked child.

    ``snapshot(folder)`` and ``outputs(folder, before)``: the pipeline's output bookkeeping,
    restricted to a stage's folder; ``on_report(kind, name, info)`` is called in a thread of the parent for
    kind "start", "ok" (info: wall_s, outputs) and "failed" (info: error)."""

    def __init__(
        self,
        stages: list,
        snapshot: Callable[[str], Any],
        outputs: Callable[[str, Any], dict],
        on_report: Callable[[str, str, dict], None],
    ) -> None:
        self.error: BaseException | None = None
        self._on_report = on_report
        ctx = multiprocessing.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(send, stages, snapshot, outputs), daemon=True)
        self._proc.start()
        send.close()
        self._recv = recv
        self._reported_end = False
        self._thread = threading.Thread(target=self._listen, daemon=True)
        self._thread.start()

    def _listen(self) -> None:
        try:
            while True:
                try:
                    kind, name, info = self._recv.recv()
                except (EOFError, OSError):
                    break
                if kind == "failed":
                    self.error = info.pop("exception")
                if kind in ("failed", "done"):
                    self._reported_end = True
                if kind != "done":
                    self._on_report(kind, name, info)
        finally:
            self._recv.close()

    def wait(self) -> None:
        """Until the child has run its stages; raises the exception of a stage that failed."""
        self._thread.join()
        self._proc.join()
        if self.error is None and not self._reported_end:
            self.error = RuntimeError(
                f"the process running stages beside the others ended with code {self._proc.exitcode} before it reported"
            )
        if self.error is not None:
            raise self.error

    def stop(self, interrupt: bool) -> None:
        """End the child: with ``interrupt`` pass it the Ctrl-C first, so it records its running
        stage as interrupted; otherwise (or if it does not end in STOP_WAIT_S) terminate it."""
        if self._proc.is_alive() and interrupt and not self._reported_end:
            try:
                os.kill(self._proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            self._proc.join(STOP_WAIT_S)
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
        self._thread.join(STOP_WAIT_S)


def _child(conn, stages, snapshot, outputs) -> None:
    from .options import SIGINT_SEEN

    current = None  # the stage under way, if a Ctrl-C comes between its report and its run
    try:
        for s in stages:
            current = s.name
            conn.send(("start", s.name, {}))
            before = snapshot(s.folder)
            ts = time.perf_counter()
            try:
                s.run()
                if SIGINT_SEEN:
                    raise KeyboardInterrupt
            except BaseException as exc:
                signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the report
                current = None
                if SIGINT_SEEN and not isinstance(exc, KeyboardInterrupt):  # a library's own error for it
                    exc = KeyboardInterrupt()
                what = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"{type(exc).__name__}: {exc}"
                conn.send(("failed", s.name, {"error": what, "exception": _picklable(exc)}))
                return
            conn.send(("ok", s.name, {"wall_s": time.perf_counter() - ts, "outputs": outputs(s.folder, before)}))
            current = None
        conn.send(("done", "", {}))
    except BaseException:  # a Ctrl-C outside a stage's run (its bookkeeping, the reports)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if current is not None:
            try:
                conn.send(("failed", current, {"error": "interrupted", "exception": KeyboardInterrupt()}))
            except OSError:
                pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # nothing left to interrupt: exit quietly
        conn.close()


def _picklable(exc: BaseException) -> BaseException:
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")
