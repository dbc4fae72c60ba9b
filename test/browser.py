"""A tiny Chrome DevTools Protocol client for tests: headless Chromium over
--remote-debugging-pipe (the browser reads commands on fd 3 and writes replies on fd 4,
NUL-separated JSON), so no websocket library and no port.

    with Browser() as browser:
        page = browser.open("file:///.../report.html")
        page.evaluate("1 + 1")
        png = page.screenshot()
        browser.errors, browser.requests

Every wait has a timeout; the context manager always kills Chromium's process group.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any


class BrowserError(RuntimeError):
    pass


def find_chromium() -> str | None:
    """Debian's chromium (or another Chromium-like browser on PATH), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _high(fd: int) -> int:
    """``fd`` moved to a number above 9 (the original is closed)."""
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
    os.close(fd)
    return moved


class Browser:
    """Headless Chromium with one page at a time; collects console errors and every network
    request that is not file:// or data: (``errors``, ``requests``)."""

    def __init__(self, executable: str | None = None, width: int = 1280, height: int = 1000,
                 timeout: float = 60.0) -> None:
        self.executable = executable or find_chromium()
        if not self.executable:
            raise BrowserError("no chromium on PATH")
        self.width, self.height, self.timeout = width, height, timeout
        self.errors: list[str] = []
        self.requests: list[str] = []
        self._next_id = 0
        self._replies: dict[int, dict] = {}
        self._events: list[dict] = []
        self._cond = threading.Condition()
        self._closed = False
        self.proc: subprocess.Popen | None = None

    # -- lifecycle --------------------------------------------------------------------------
    def __enter__(self) -> Browser:
        self._profile = tempfile.mkdtemp(prefix="locoman-chromium-")
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # The child's ends move above fd 9, so putting them on 3 and 4 clobbers neither.
        to_browser_r, from_browser_w = (_high(fd) for fd in (to_browser_r, from_browser_w))
        args = [self.executable, "--headless", "--no-sandbox", "--disable-gpu",
                "--remote-debugging-pipe", f"--user-data-dir={self._profile}",
                "--no-first-run", "--no-default-browser-check", "--disable-extensions",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-default-apps", "--metrics-recording-only", "--mute-audio",
                "--hide-scrollbars", "--allow-file-access-from-files",
                f"--window-size={self.width},{self.height}", "about:blank"]
        # bash (dash takes no fd above 9) puts the pipes on fds 3 and 4, then becomes
        # Chromium (same pid).
        r, w = to_browser_r, from_browser_w
        script = f'exec "$@" 3<&{r} 4>&{w} {r}<&- {w}>&-'
        self._log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(["/bin/bash", "-c", script, "bash", *args],
                                     pass_fds=(r, w), stdin=subprocess.DEVNULL,
                                     stdout=self._log, stderr=self._log, start_new_session=True)
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        try:
            self.call("Browser.getVersion")
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                pass
        for fd in (getattr(self, "_to_browser", None), getattr(self, "_from_browser", None)):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._to_browser = self._from_browser = None
        if getattr(self, "_profile", None):
            shutil.rmtree(self._profile, ignore_errors=True)
            self._profile = None

    def log_tail(self, n: int = 2000) -> str:
        """The end of Chromium's own stderr, for a failure message."""
        try:
            self._log.seek(0)
            return self._log.read().decode(errors="replace")[-n:]
        except (OSError, ValueError):
            return ""

    # -- protocol ---------------------------------------------------------------------------
    def _read(self) -> None:
        buffer = b""
        while True:
            try:
                chunk = os.read(self._from_browser, 1 << 16)
            except (OSError, TypeError):
                chunk = b""
            if not chunk:
                with self._cond:
                    self._closed = True
                    self._cond.notify_all()
                return
            buffer += chunk
            *messages, buffer = buffer.split(b"\0")
            for raw in messages:
                message = json.loads(raw)
                with self._cond:
                    if "id" in message:
                        self._replies[message["id"]] = message
                    else:
                        self._on_event(message)
                        self._events.append(message)
                    self._cond.notify_all()

    def _on_event(self, message: dict) -> None:
        method, params = message.get("method"), message.get("params", {})
        if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            text = " ".join(str(a.get("value", a.get("description", "")))
                            for a in params.get("args", []))
            self.errors.append(f"console.{params['type']}: {text}")
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            exception = details.get("exception", {})
            self.errors.append(f"exception: {exception.get('description') or details.get('text')}")
        elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
            entry = params["entry"]
            self.errors.append(f"log: {entry.get('text')} {entry.get('url', '')}".strip())
        elif method == "Network.requestWillBeSent":
            url = params.get("request", {}).get("url", "")
            if not url.startswith(("file:", "data:")):
                self.requests.append(url)

    def call(self, method: str, params: dict | None = None, session: str | None = None,
             timeout: float | None = None) -> dict:
        """Sends one command and waits for its reply; raises BrowserError on an error reply."""
        with self._cond:
            self._next_id += 1
            ident = self._next_id
        message = {"id": ident, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        data = json.dumps(message).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self._to_browser, data):]
        except (OSError, TypeError) as e:
            raise BrowserError(f"chromium is gone ({e}); its log: {self.log_tail()}") from e
        deadline = time.monotonic() + (timeout or self.timeout)
        with self._cond:
            while ident not in self._replies:
                left = deadline - time.monotonic()
                if self._closed or left <= 0:
                    why = "closed its pipe" if self._closed else "did not answer in time"
                    raise BrowserError(f"{method}: chromium {why}; its log: {self.log_tail()}")
                self._cond.wait(min(left, 0.5))
            reply = self._replies.pop(ident)
        if "error" in reply:
            raise BrowserError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def wait_event(self, method: str, session: str | None = None,
                   timeout: float | None = None) -> dict:
        deadline = time.monotonic() + (timeout or self.timeout)
        with self._cond:
            while True:
                for i, e in enumerate(self._events):
                    if e.get("method") == method and session in (None, e.get("sessionId")):
                        return self._events.pop(i)
                left = deadline - time.monotonic()
                if self._closed or left <= 0:
                    raise BrowserError(f"no {method} from chromium in time")
                self._cond.wait(min(left, 0.5))

    def open(self, url: str, timeout: float | None = None) -> Page:
        """A new page (tab) showing ``url``, once its load event has fired."""
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.call("Target.attachToTarget",
                            {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Network", "Page"):
            self.call(f"{domain}.enable", session=session)
        self.call("Emulation.setDeviceMetricsOverride", {"width": self.width, "height": self.height,
                                                         "deviceScaleFactor": 1, "mobile": False},
                  session=session)
        self.call("Page.navigate", {"url": url}, session=session)
        self.wait_event("Page.loadEventFired", session, timeout)
        return Page(self, session)


class Page:
    def __init__(self, browser: Browser, session: str) -> None:
        self.browser, self.session = browser, session

    def evaluate(self, expression: str, timeout: float | None = None) -> Any:
        """The JSON value of ``expression`` (promises awaited); raises BrowserError if it throws."""
        result = self.browser.call("Runtime.evaluate",
                                   {"expression": expression, "returnByValue": True,
                                    "awaitPromise": True},
                                   session=self.session, timeout=timeout)
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            why = details.get("exception", {}).get("description") or details.get("text")
            raise BrowserError(f"{expression!r} threw: {why}")
        return result.get("result", {}).get("value")

    def wait_for(self, expression: str, timeout: float = 60.0, interval: float = 0.2) -> Any:
        """Polls ``expression`` until it is truthy; raises BrowserError after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise BrowserError(f"{expression!r} still false after {timeout} s")
            time.sleep(interval)

    def screenshot(self, clip: dict | None = None, full_page: bool = False) -> bytes:
        """A PNG of the viewport, of the whole page, or of ``clip`` {x, y, width, height} in
        CSS pixels of the page."""
        params: dict[str, Any] = {"format": "png",
                                  "captureBeyondViewport": full_page or clip is not None}
        if full_page:
            metrics = self.browser.call("Page.getLayoutMetrics", session=self.session)
            size = metrics["cssContentSize"]
            clip = {"x": 0, "y": 0, "width": size["width"], "height": size["height"]}
        if clip:
            params["clip"] = dict(clip, scale=1)
        data = self.browser.call("Page.captureScreenshot", params, session=self.session)["data"]
        return base64.b64decode(data)

    def mouse(self, kind: str, x: float, y: float, buttons: int = 1) -> None:
        """One mouse event at viewport point (x, y): kind is mousePressed, mouseMoved or
        mouseReleased, with the left button."""
        self.browser.call("Input.dispatchMouseEvent",
                          {"type": kind, "x": x, "y": y, "button": "left", "buttons": buttons,
                           "clickCount": 1}, session=self.session)

    def click(self, x: float, y: float) -> None:
        self.mouse("mousePressed", x, y)
        self.mouse("mouseReleased", x, y, buttons=0)

    def drag(self, start: tuple[float, float], end: tuple[float, float], steps: int = 8) -> None:
        self.mouse("mousePressed", *start)
        for k in range(1, steps + 1):
            f = k / steps
            self.mouse("mouseMoved", start[0] + f * (end[0] - start[0]),
                       start[1] + f * (end[1] - start[1]))
        self.mouse("mouseReleased", *end, buttons=0)

    def viewport_box(self, selector: str) -> dict:
        """The viewport box {x, y, width, height} of ``selector``, scrolled into view first."""
        box = self.evaluate(f"(() => {{ const e = document.querySelector({json.dumps(selector)});"
                            " e.scrollIntoView({block: 'center'});"
                            " const r = e.getBoundingClientRect();"
                            " return {x: r.left, y: r.top, width: r.width, height: r.height}; })()")
        if not box or box["width"] <= 0:
            raise BrowserError(f"{selector} has no box")
        return box

    def element_clip(self, selector: str) -> dict:
        """The page box {x, y, width, height} of the first element matching ``selector``."""
        box = self.evaluate(f"(() => {{ const r = document.querySelector({json.dumps(selector)})"
                            ".getBoundingClientRect(); return {x: r.left + window.scrollX, "
                            "y: r.top + window.scrollY, width: r.width, height: r.height}; })()")
        if not box or box["width"] <= 0:
            raise BrowserError(f"{selector} has no box")
        return box


def save(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path
