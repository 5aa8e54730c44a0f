"""The shared process set-up: stopping on a signal whichever thread the kernel gives it to; one BLAS thread."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

# A process signal can land on any thread; zenoh runs many. Deliver it to a worker thread on purpose.
SCRIPT = textwrap.dedent("""
    import signal, sys, threading, time
    from common.service_main import stop_event
    stop = stop_event() if sys.argv[1] == "ours" else threading.Event()
    if sys.argv[1] == "plain":
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
    worker = threading.Thread(target=lambda: time.sleep(30), daemon=True)
    worker.start()
    threading.Timer(0.3, lambda: signal.pthread_kill(worker.ident, signal.SIGTERM)).start()
    stop.wait()
    print("stopped")
""")


def _run(kind: str, timeout_s: float) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run([sys.executable, "-c", SCRIPT, kind], capture_output=True, text=True,
                              timeout=timeout_s, cwd=str(Path(__file__).parents[1]))
    except subprocess.TimeoutExpired:
        return None


def test_stop_event_wakes_when_the_signal_lands_on_another_thread():
    done = _run("ours", timeout_s=10)
    assert done is not None and done.returncode == 0 and "stopped" in done.stdout, done


def test_a_plain_event_would_miss_it():  # the failure the StopEvent exists for (seen in CI once)
    assert _run("plain", timeout_s=3) is None


BLAS = textwrap.dedent("""
    import ctypes, glob, os, sys
    import services.grasp.core  # noqa: F401  (the package import comes first, as in python -m services.x)
    import numpy
    libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__), os.pardir, "numpy.libs", "*openblas*"))
    n = ctypes.CDLL(libs[0]).scipy_openblas_get_num_threads64_() if libs else -1
    print(os.environ["OPENBLAS_NUM_THREADS"], n)
""")


def test_a_service_process_runs_one_blas_thread_unless_told_otherwise():
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    root = str(Path(__file__).parents[1])
    out = subprocess.run([sys.executable, "-c", BLAS], capture_output=True, text=True, timeout=60, cwd=root, env=env)
    var, n = out.stdout.split()
    assert var == "1" and n in ("1", "-1"), out  # -1: numpy built against another BLAS (the variable still set)
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", BLAS], capture_output=True, text=True, timeout=60, cwd=root, env=env)
    assert out.stdout.split()[0] == "2"  # the user's choice stands
