"""App latency: key press → the frame that reflects it, painted in headless Chromium (target ≤ 100 ms).

Starts ``skillweave serve``'s app on a free localhost port, opens the teleoperation page in Debian's
chromium (Playwright with ``executable_path``), presses arrow keys and reads the page's own timings:
``performance.now()`` at keydown to the animation frame after the first frame whose ``ack`` is that
key message has decoded. Also reports the frame rate the page received (control rate 20 Hz) and the
server's per-frame cost (one env step + render + PNG encode), measured in-process.

    .venv/bin/python benchmarks/bench_app_latency.py [--presses 50] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from skillweave.app.server import AppConfig, ServerThread, create_app
from skillweave.app.teleop import TeleopSession, TeleopStore


def server_frame_ms(n: int = 200) -> float:
    """Mean ms of one control tick's work on the server: step + render + encode."""
    with tempfile.TemporaryDirectory() as d:
        s = TeleopSession(TeleopStore(Path(d)))
        s.set_keys(["right"], 1)
        t0 = time.perf_counter()
        for i in range(n):
            if i % 100 == 0:
                s.reset()
            s.step()
            s.frame()
        return (time.perf_counter() - t0) / n * 1000


def browser_latency(presses: int) -> dict[str, float]:
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("chromium is not installed (apt-get install chromium)")
    with tempfile.TemporaryDirectory() as d, ServerThread(create_app(AppConfig(data_dir=Path(d), traces_dir=Path(d)))
                                                           ) as url, sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        page = b.new_page()
        page.goto(url + "/")
        page.wait_for_function("window.sw && window.sw.connected && window.sw.frames > 5")
        for i in range(presses):
            key = "ArrowUp" if i % 2 == 0 else "ArrowDown"
            page.keyboard.down(key)
            page.wait_for_function(f"window.sw.latencies.length > {i}")
            page.keyboard.up(key)
            page.wait_for_timeout(30)
        lat = page.evaluate("window.sw.latencies")
        fps = page.evaluate("window.sw.fps")
        size = page.evaluate("[0, 0].map((_, i) => document.getElementById('frame')"
                             "[i ? 'naturalHeight' : 'naturalWidth'])")
        b.close()
    lat = sorted(lat)
    return {"presses": len(lat), "latency_ms_mean": statistics.mean(lat), "latency_ms_median": statistics.median(lat),
            "latency_ms_p95": lat[int(0.95 * (len(lat) - 1))], "latency_ms_max": lat[-1], "frame_rate_hz": fps,
            "render_px": size}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presses", type=int, default=50)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    out = {"server_tick_ms": server_frame_ms(), **browser_latency(args.presses), "control_hz": 20,
           "target_latency_ms": 100, "cpu_count": os.cpu_count()}
    out["meets_target"] = out["latency_ms_p95"] <= out["target_latency_ms"]
    print(json.dumps(out, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
