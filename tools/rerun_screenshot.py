"""
Screenshot a Rerun recording in the web viewer, headless: how docs/RERUN.md's picture is made.

Serves FILE.rrd as a person on a headless bench would (``rerun --serve-web --bind
127.0.0.1 FILE.rrd``, on free loopback ports), opens the viewer in Debian's headless
Chromium, driven over --remote-debugging-pipe (no debugging port; the page can reach
nothing but loopback), waits for it to draw and saves a PNG.
Usage: python tools/rerun_screenshot.py FILE.rrd OUT.png [--wait-s 40] [--size 1600x1000]
The test of headless viewing (test/io/test_rerun_web.py) uses the same Browser.
"""

import argparse
import base64
import fcntl
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np

CHROMIUM_CANDIDATES = ('/usr/lib/chromium/chromium', 'chromium-headless-shell', 'chromium')
INSTALL_HINT = 'apt-get install -y chromium'
WINDOW = (1280, 800)


def find_chromium():
    """Return the Chromium binary (Debian's real one, not its wrapper script), or None."""
    for name in CHROMIUM_CANDIDATES:
        path = name if os.path.isabs(name) else shutil.which(name)
        if path and os.access(path, os.X_OK):
            return path
    return None


def free_port():
    """Return a TCP port nobody listens on at 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class Browser:
    """Headless Chromium driven through the DevTools protocol on a pipe (fds 3 and 4)."""

    def __init__(self, binary, user_data_dir, window=WINDOW):
        """Start Chromium with the required flags and attach to a fresh page."""
        to_child, self._to_chromium = os.pipe()
        self._from_chromium, from_child = os.pipe()

        def wire_fds():
            a = fcntl.fcntl(to_child, fcntl.F_DUPFD, 10)
            b = fcntl.fcntl(from_child, fcntl.F_DUPFD, 10)
            os.dup2(a, 3)
            os.dup2(b, 4)

        flags = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic',
                 '--no-first-run', '--disable-background-networking',
                 '--disable-component-update', '--disable-sync', '--disable-dev-shm-usage',
                 # Only loopback: no name resolves, so the page cannot call anywhere else.
                 '--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1',
                 f'--user-data-dir={user_data_dir}', '--remote-debugging-pipe',
                 f'--window-size={window[0]},{window[1]}', 'about:blank']
        self.process = subprocess.Popen([binary, *flags], preexec_fn=wire_fds, close_fds=False,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_child)
        os.close(from_child)
        self._buffer, self._id = b'', 0
        target = self.call('Target.createTarget', url='about:blank')['targetId']
        self.session = self.call('Target.attachToTarget', targetId=target,
                                 flatten=True)['sessionId']

    def call(self, method, session=None, **params):
        """Send one command and return its result (events are skipped)."""
        self._id += 1
        message = {'id': self._id, 'method': method, 'params': params}
        if session:
            message['sessionId'] = session
        os.write(self._to_chromium, json.dumps(message).encode() + b'\0')
        while True:
            while b'\0' in self._buffer:
                raw, self._buffer = self._buffer.split(b'\0', 1)
                reply = json.loads(raw)
                if reply.get('id') == self._id:
                    if 'error' in reply:
                        raise RuntimeError(f'{method}: {reply["error"]}')
                    return reply['result']
            chunk = os.read(self._from_chromium, 1 << 20)
            if not chunk:
                raise RuntimeError('chromium closed the debugging pipe')
            self._buffer += chunk

    def page(self, method, **params):
        """Call a command on the attached page."""
        return self.call(method, session=self.session, **params)

    def evaluate(self, expression):
        """Return the value of a JavaScript expression on the page."""
        return self.page('Runtime.evaluate', expression=expression,
                         returnByValue=True)['result'].get('value')

    def screenshot(self, path):
        """Save a PNG screenshot and return it as an (h, w, 3) uint8 array."""
        from PIL import Image

        data = base64.b64decode(self.page('Page.captureScreenshot', format='png')['data'])
        with open(path, 'wb') as f:
            f.write(data)
        with Image.open(path) as image:
            return np.asarray(image.convert('RGB'))

    def close(self):
        """Stop Chromium and close the pipes."""
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._to_chromium)
        os.close(self._from_chromium)


def serve_recording(path, grpc_port, web_port, env=None):
    """Start `rerun --serve-web --bind 127.0.0.1 FILE.rrd`; return (process, viewer URL)."""
    from skirt_ros.io.rerun_sink import rerun_cli_path, viewer_url, wait_for_port

    process = subprocess.Popen(
        [rerun_cli_path(), '--serve-web', '--bind', '127.0.0.1', '--port', str(grpc_port),
         '--web-viewer-port', str(web_port), str(path)], env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_port('127.0.0.1', web_port, 30.0)
        wait_for_port('127.0.0.1', grpc_port, 30.0)
    except TimeoutError:
        process.terminate()
        raise
    return process, viewer_url('127.0.0.1', grpc_port, web_port)


def main(argv=None):
    """Serve the recording, screenshot the viewer after --wait-s seconds, stop both."""
    from skirt_ros.io.rerun_sink import private_rerun_env

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('rrd')
    parser.add_argument('png')
    parser.add_argument('--wait-s', type=float, default=40.0,
                        help='seconds for the wasm viewer to load and draw [40]')
    parser.add_argument('--size', default='1600x1000', help='window WIDTHxHEIGHT [1600x1000]')
    args = parser.parse_args(argv)
    binary = find_chromium()
    if binary is None:
        print(f'rerun_screenshot: no Chromium; {INSTALL_HINT}', file=sys.stderr)
        return 2
    home = tempfile.mkdtemp(prefix='rerun_screenshot_')
    window = tuple(int(v) for v in args.size.split('x'))
    server, url = serve_recording(args.rrd, free_port(), free_port(),
                                  env=private_rerun_env(os.path.join(home, 'cli')))
    browser = Browser(binary, os.path.join(home, 'chromium'), window)
    try:
        browser.page('Page.navigate', url=url)
        time.sleep(args.wait_s)
        browser.screenshot(args.png)
    finally:
        browser.close()
        server.terminate()
        server.wait(timeout=20)
        shutil.rmtree(home, ignore_errors=True)
    print(f'rerun_screenshot: {args.png} from {url}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
