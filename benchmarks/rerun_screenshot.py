"""A screenshot of a Rerun recording in the web viewer, taken in Chromium on a virtual display (docs/rerun.md).

::

    python benchmarks/rerun_screenshot.py lap.rrd docs/rerun_failure.png --wait 480

Serves the web viewer (``rerun.serve_web_viewer``) and ``lap.rrd`` on free localhost ports, opens them in Chromium on
an Xvfb display (WebGL through SwiftShader, the CPU renderer: no GPU needed), waits ``--wait`` seconds
of real time for the viewer to load and draw, moves the time cursor to the recording's end (the
viewer's End key: a failed lap ends where it failed) and saves the page as PNG through the DevTools
protocol. Needs ``chromium`` and ``Xvfb`` (Debian: ``apt-get install chromium xvfb``) and the ``viz`` extra.

Why not ``chromium --headless``: there the viewer's WebAssembly keeps the page's main thread busy, so
a DevTools capture never returns, and ``--screenshot --virtual-time-budget`` shots show the loading
screen whenever the WebAssembly compiles slower than the virtual time runs out (a loaded machine).
"""

from __future__ import annotations

import argparse
import base64
import functools
import http.server
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

from websockets.sync.client import connect


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stop_group(proc: subprocess.Popen) -> None:
    """Stop ``proc`` and its children (its own process group): SIGTERM, then SIGKILL after 10 s."""
    for sig, grace in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=grace)
            return
        except subprocess.TimeoutExpired:
            continue


def free_display() -> int:
    """An X display number with no server (no lock file)."""
    return next(n for n in range(90, 200) if not Path(f"/tmp/.X{n}-lock").exists())


def wait_for_http(url: str, timeout: float) -> str:
    """The body of ``url`` once it answers (polling), or a RuntimeError after ``timeout`` s."""
    end = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                return r.read().decode()
        except OSError:
            if time.monotonic() > end:
                raise RuntimeError(f"{url} did not answer within {timeout:.0f} s") from None
            time.sleep(0.3)


class _FileHandler(http.server.SimpleHTTPRequestHandler):
    """Serves the recording's folder to the viewer page (another port: a cross-origin fetch)."""

    def end_headers(self) -> None:
        self.send_header("Access-Control-Allow-Origin", "*")
        super().end_headers()

    def log_message(self, *args) -> None:
        pass


def screenshot(rrd: Path, out: Path, width: int, height: int, wait: float, browser: str, settle: float = 20.0) -> Path:
    import rerun as rr

    rrd = rrd.resolve()
    web, files, devtools = free_port(), free_port(), free_port()
    # The viewer fetches the .rrd over HTTP, which it loads faster than the same data streamed over gRPC.
    server = http.server.ThreadingHTTPServer(("127.0.0.1", files), functools.partial(_FileHandler, directory=str(rrd.parent)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    rr.serve_web_viewer(web_port=web, open_browser=False)
    profile = tempfile.mkdtemp(prefix="rerun-shot-")
    display = f":{free_display()}"
    xvfb = subprocess.Popen(
        ["Xvfb", display, "-screen", "0", f"{width}x{height}x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    chrome = None
    try:
        wait_for_http(f"http://127.0.0.1:{web}/", 60)
        chrome = subprocess.Popen(
            [
                browser,
                "--no-sandbox",
                "--no-first-run",
                "--kiosk",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--window-position=0,0",
                f"--window-size={width},{height}",
                f"--remote-debugging-port={devtools}",
                f"--user-data-dir={profile}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
            env={**os.environ, "DISPLAY": display},
        )
        pages = json.loads(wait_for_http(f"http://127.0.0.1:{devtools}/json/list", 60))
        page = next(p for p in pages if p.get("type") == "page")
        url = f"http://127.0.0.1:{web}/?url={urllib.parse.quote(f'http://127.0.0.1:{files}/{rrd.name}', safe='')}"
        with connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=30) as ws:
            calls = iter(range(1, 1 << 30))

            def call(method: str, **params) -> dict:
                n = next(calls)
                ws.send(json.dumps({"id": n, "method": method, "params": params}))
                while True:
                    msg = json.loads(ws.recv(timeout=120))
                    if msg.get("id") == n:
                        if "error" in msg:
                            raise RuntimeError(f"{method}: {msg['error']}")
                        return msg.get("result", {})

            call("Page.enable")
            call("Page.navigate", url=url)
            time.sleep(wait)
            # The viewer's "End of timeline" (its End key): the time cursor to the recording's end.
            call("Runtime.evaluate", expression="document.getElementById('the_canvas_id').focus()")
            for kind in ("rawKeyDown", "keyUp"):
                call("Input.dispatchKeyEvent", type=kind, key="End", code="End", windowsVirtualKeyCode=35)
            time.sleep(settle)
            data = call("Page.captureScreenshot", format="png")["data"]
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_bytes(base64.b64decode(data))
        tmp.replace(out)
        return out
    finally:
        for proc in (chrome, xvfb):
            if proc is not None:
                stop_group(proc)
        server.shutdown()
        shutil.rmtree(profile, ignore_errors=True)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("rrd", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--width", type=int, default=1600)
    p.add_argument("--height", type=int, default=1000)
    p.add_argument("--wait", type=float, default=40.0, help="seconds of real time for the viewer to load and draw")
    p.add_argument("--settle", type=float, default=20.0, help="seconds to let the viewer redraw after moving the time cursor")
    p.add_argument("--browser", default="chromium")
    args = p.parse_args()
    if not args.rrd.is_file():
        print(f"rerun_screenshot: {args.rrd}: no such file", file=sys.stderr)
        return 2
    for tool in (args.browser, "Xvfb"):
        if shutil.which(tool) is None:
            print(f"rerun_screenshot: {tool} not found (Debian: apt-get install chromium xvfb)", file=sys.stderr)
            return 2
    print(f"wrote {screenshot(args.rrd, args.out, args.width, args.height, args.wait, args.browser, args.settle)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
