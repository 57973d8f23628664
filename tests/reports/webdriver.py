"""A minimal W3C WebDriver client (stdlib only) for headless Chromium in tests.

Drives Debian's chromium through chromedriver: open a page, read the browser console log and
the performance (network) log, run a script. Just enough to test that a report renders.
"""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import time
import urllib.request
from pathlib import Path
from typing import Any

CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
                 '--disable-dev-shm-usage', '--no-first-run']


def find_browser() -> tuple[str, str] | None:
    """Return (chromium, chromedriver) paths, or None if either is missing."""
    browser = shutil.which('chromium') or shutil.which('chromium-browser')
    driver = shutil.which('chromedriver')
    return (browser, driver) if browser and driver else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


class Browser:
    """One chromedriver process and one headless Chromium session."""

    def __init__(self, browser: str, driver: str) -> None:
        self.port = _free_port()
        self.proc = subprocess.Popen([driver, f'--port={self.port}', '--allowed-ips=127.0.0.1'],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 20
        while True:
            try:
                self._call('GET', '/status')
                break
            except OSError:
                if time.monotonic() > deadline:
                    self.proc.kill()
                    raise
                time.sleep(0.1)
        caps = {'capabilities': {'alwaysMatch': {
            'browserName': 'chrome',
            'goog:chromeOptions': {'binary': browser, 'args': CHROMIUM_ARGS},
            'goog:loggingPrefs': {'browser': 'ALL', 'performance': 'ALL'},
        }}}
        self.session = self._call('POST', '/session', caps)['sessionId']

    def _call(self, method: str, path: str, body: dict[str, Any] | None = None) -> Any:
        data = json.dumps(body).encode() if body is not None else None
        req = urllib.request.Request(f'http://127.0.0.1:{self.port}{path}', data=data,
                                     method=method, headers={'Content-Type': 'application/json'})
        with urllib.request.urlopen(req, timeout=60) as resp:
            payload = json.loads(resp.read())
        return payload.get('value', payload)

    def open(self, path: Path) -> None:
        """Navigate to a local file and wait for it to load."""
        self._call('POST', f'/session/{self.session}/url', {'url': path.resolve().as_uri()})

    def run(self, script: str) -> Any:
        """Run JavaScript in the page and return its result."""
        return self._call('POST', f'/session/{self.session}/execute/sync',
                          {'script': script, 'args': []})

    def log(self, kind: str) -> list[dict[str, Any]]:
        """Return and clear the 'browser' (console) or 'performance' (DevTools) log."""
        return self._call('POST', f'/session/{self.session}/se/log', {'type': kind})

    def requested_urls(self) -> list[str]:
        """URLs the page requested since the last call (from DevTools Network events)."""
        urls = []
        for entry in self.log('performance'):
            message = json.loads(entry['message'])['message']
            if message.get('method') == 'Network.requestWillBeSent':
                urls.append(message['params']['request']['url'])
        return urls

    def close(self) -> None:
        """End the session and the driver."""
        try:
            self._call('DELETE', f'/session/{self.session}')
        finally:
            self.proc.terminate()
            self.proc.wait(timeout=10)
