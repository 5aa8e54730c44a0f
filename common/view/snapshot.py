"""PNG snapshots of an ``.rrd`` through a headless Rerun viewer (CPU: Mesa's Vulkan driver, about 2-5 s a shot).

The viewer is started on a free loopback port, driven with ``rerun.experimental.ViewerClient``, and ended by
its PID.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

from common.bus_config import free_loopback_port
from common.errors import BinpickError

__all__ = ["rerun_executable", "snapshot"]



def rerun_executable() -> str:
    """The rerun binary itself (rerun-sdk's ``rerun_cli``), not the ``rerun`` script that runs it as a child:
    a signal sent to its PID then reaches the process that holds the port and the files."""
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).with_name("rerun")
        if exe.exists():
            return str(exe)
    except ImportError:
        pass
    cand = Path(sys.executable).with_name("rerun")
    exe = str(cand) if cand.exists() else shutil.which("rerun")
    if not exe:
        raise BinpickError("the rerun executable (rerun-sdk) is not installed")
    return exe


def snapshot(rrd: str | Path, out_dir: str | Path, moments: list[tuple[str, int]] = (), settle_s: float = 3.0,
             timeout_s: float = 60.0, max_shots: int = 6) -> list[Path]:
    """Open ``rrd`` in a headless viewer and save screenshots of the whole window to ``out_dir``: one at each of
    the first ``max_shots - 1`` ``moments`` (label, stamp [ns]) and one at the end."""
    import numpy as np
    import rerun.experimental as rx

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    port = free_loopback_port()
    proc = subprocess.Popen([rerun_executable(), "--headless", "--bind", "127.0.0.1", "--port", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + timeout_s
        client = None
        while client is None:
            try:
                client = rx.ViewerClient(f"rerun+http://127.0.0.1:{port}/proxy")
            except Exception as exc:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise BinpickError(f"the headless Rerun viewer did not start: {exc}") from exc
                time.sleep(0.2)
        client.open(str(Path(rrd).resolve()))
        time.sleep(settle_s)  # the viewer renders asynchronously; nothing to wait on but time
        shots = []
        for label, stamp in list(moments)[:max_shots - 1]:
            client.set_time("time", timestamp=np.datetime64(int(stamp), "ns"), play_state="paused")
            time.sleep(settle_s / 2)
            shots.append(out_dir / f"{Path(rrd).stem}_{label}.png")
            client.save_screenshot(str(shots[-1]))
        client.set_time("time", timestamp=np.datetime64(2**62, "ns"), play_state="paused")
        time.sleep(settle_s / 2)
        shots.append(out_dir / f"{Path(rrd).stem}_end.png")
        client.save_screenshot(str(shots[-1]))
        return shots
    finally:
        proc.kill()
        proc.wait(timeout=10)
