"""
A headless Chromium on a loopback web server, driven over its DevTools protocol.

The documentation site's check (test/test_rosdoc2.py) loads its pages in this real browser.
Chromium talks the protocol on a pipe (``--remote-debugging-pipe``: it reads commands on its
fd 3 and writes answers and events on its fd 4, each a JSON text ending in a NUL byte), so it
opens no port. Its host resolver answers "not found" for every name but 127.0.0.1 and it runs
without background networking: a page reaches the loopback server only, and every request a
page makes is recorded, to be checked.

Imported by the tests that use a browser; not a test module itself.
"""

import base64
from dataclasses import dataclass, field
import fcntl
import functools
import http.server
import json
import os
import select
import signal
import threading
import time
from typing import Callable, Dict, List, Optional
import urllib.parse

#: What Chromium is started with, besides the pipe and its profile folder.
CHROMIUM_FLAGS = [
    '--headless', '--no-sandbox', '--disable-gpu', '--window-size=1280,900',
    '--hide-scrollbars', '--mute-audio', '--no-first-run', '--no-default-browser-check',
    # Nothing but the loopback address resolves, no proxy, no traffic of the browser's own.
    # (Traced with strace on a crawl of the site: TCP connections to the loopback server only;
    # its other sockets are UDP ones it connects, sending nothing, to learn its addresses.)
    '--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1', '--no-proxy-server',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--disable-extensions', '--disable-default-apps', '--disable-domain-reliability',
    '--disable-breakpad', '--no-pings', '--disable-features=Translate,OptimizationHints,'
    'MediaRouter,AutofillServerCommunication,CertificateTransparencyComponentUpdater',
]
#: What Chromium asks every site for by itself, for a page that names no icon (the site's pages
#: name none): the browser's request, not the page's, left out (it may never report an end).
BROWSER_ICON_PATH = '/favicon.ico'
#: How long the browser may keep what the loopback server sent, s (longer than any check).
CACHE_LIFETIME_S = 3600
#: The longest wait for one answer or event of the browser, s.
ANSWER_TIMEOUT_S = 60.0
#: What the page hands back after its load: every link's and image's resolved address, each
#: image's decoded width (0: missing or not an image), and the ids a fragment may name.
PAGE_CONTENT_SCRIPT = """JSON.stringify({
  links: Array.from(document.querySelectorAll('a[href]'), a => a.href),
  images: Array.from(document.images,
                     i => ({src: i.currentSrc || i.src, complete: i.complete,
                            width: i.naturalWidth})),
  ids: Array.from(document.querySelectorAll('[id]'), e => e.id).concat(
       Array.from(document.querySelectorAll('a[name]'), a => a.name)),
  title: document.title,
})"""


class BrowserError(RuntimeError):
    """The browser failed, answered with an error, or not within the bound."""


@dataclass
class Request:
    """One request a page made, and how it ended."""

    url: str
    kind: str
    #: The navigation the request belongs to (Chromium's loader id of the document).
    loader: str
    status: Optional[int] = None
    failure: Optional[str] = None
    finished: bool = False


@dataclass
class PageVisit:
    """What loading one page showed."""

    url: str
    #: The HTTP status of the page itself.
    status: Optional[int]
    title: str
    links: List[str]
    #: ``{'src', 'complete', 'width'}`` per image of the page, ``width`` its natural width.
    images: List[dict]
    ids: List[str]
    requests: List[Request] = field(default_factory=list)
    #: The JavaScript exceptions the page threw.
    exceptions: List[str] = field(default_factory=list)


class SiteServer:
    """Serve a folder on 127.0.0.1 (a free port), in a thread, until closed."""

    def __init__(self, folder: str) -> None:
        """
        Start serving ``folder``.

        :param folder: the site's root folder.
        """
        handler = functools.partial(QuietHandler, directory=folder)
        self._server = http.server.ThreadingHTTPServer(('127.0.0.1', 0), handler)
        self.origin = f'http://127.0.0.1:{self._server.server_address[1]}'
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop serving."""
        self._server.shutdown()
        self._server.server_close()
        self._thread.join()


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    """The standard file handler, its answers cacheable, without a log line per request."""

    def end_headers(self) -> None:
        """
        Let the browser keep what it loaded, as from a web host.

        Each page's shared files load once, then come from the browser's cache, still
        reported as the page's requests.
        """
        self.send_header('Cache-Control', f'max-age={CACHE_LIFETIME_S}')
        super().end_headers()

    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 (the base's name)
        """Log nothing."""


class Browser:
    """A headless Chromium, its protocol on a pipe; events go to one listener."""

    def __init__(self, executable: str, profile_folder: str, log_path: str) -> None:
        """
        Start Chromium.

        :param executable: the ``chromium`` command.
        :param profile_folder: an empty folder, the browser's profile.
        :param log_path: where the browser's stdout and stderr go.
        """
        commands_read, self._commands = os.pipe()
        self._answers, answers_write = os.pipe()
        # posix_spawn puts the pipe ends where Chromium looks for them (fds 3 and 4) in the
        # child only: these copies (above 4, so that neither is overwritten before it is
        # placed) are close-on-exec, their copies by dup2 are not.
        moved = [fcntl.fcntl(end, fcntl.F_DUPFD_CLOEXEC, 5)
                 for end in (commands_read, answers_write)]
        actions = [
            (os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0),
            (os.POSIX_SPAWN_OPEN, 1, log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644),
            (os.POSIX_SPAWN_DUP2, 1, 2),
            (os.POSIX_SPAWN_DUP2, moved[0], 3),
            (os.POSIX_SPAWN_DUP2, moved[1], 4),
        ]
        arguments = [executable, *CHROMIUM_FLAGS, '--remote-debugging-pipe',
                     f'--user-data-dir={profile_folder}', 'about:blank']
        # Its own session: the browser's helper processes end with it on a kill.
        self.pid = os.posix_spawn(executable, arguments, dict(os.environ),
                                  file_actions=actions, setsid=True)
        for descriptor in {commands_read, answers_write, *moved}:
            os.close(descriptor)
        self._buffer = b''
        self._next_id = 0
        self.listener: Callable[[dict], None] = lambda event: None

    def command(self, method: str, params: Optional[dict] = None,
                session: Optional[str] = None) -> dict:
        """
        Send one command, pass the events that arrive meanwhile on, and return its result.

        :param method: the protocol method, e.g. ``Page.navigate``.
        :param params: its parameters.
        :param session: the page session it is for; none: the browser's.
        """
        self._next_id += 1
        message = {'id': self._next_id, 'method': method, 'params': params or {}}
        if session is not None:
            message['sessionId'] = session
        os.write(self._commands, json.dumps(message).encode() + b'\0')
        while True:
            answer = self._receive()
            if answer.get('id') == message['id']:
                if 'error' in answer:
                    raise BrowserError(f'{method}: {answer["error"]}')
                return answer['result']

    def wait(self, done: Callable[[], bool]) -> None:
        """
        Pass events on to the listener until ``done()`` holds.

        :param done: the condition, on what the listener recorded.
        """
        while not done():
            self._receive()

    def _receive(self) -> dict:
        """Return the next message; an event also goes to the listener."""
        deadline = time.monotonic() + ANSWER_TIMEOUT_S
        while b'\0' not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._answers], [], [], left)[0]:
                raise BrowserError(f'no message from the browser in {ANSWER_TIMEOUT_S:g} s')
            chunk = os.read(self._answers, 1 << 20)
            if not chunk:
                raise BrowserError('the browser closed its pipe (it ended)')
            self._buffer += chunk
        text, self._buffer = self._buffer.split(b'\0', 1)
        message = json.loads(text)
        if 'method' in message:
            self.listener(message)
        return message

    def close(self) -> None:
        """Close the browser; end its process group if it does not end by itself."""
        try:
            self.command('Browser.close')
            self.wait(lambda: False)
        except (BrowserError, OSError):
            pass  # it closed the pipe as it ended, had ended, or hangs: the kill ends it
        finally:
            try:
                os.killpg(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            os.waitpid(self.pid, 0)
            os.close(self._commands)
            os.close(self._answers)


class Tab:
    """One page of the browser: load addresses, read what they show."""

    def __init__(self, browser: Browser) -> None:
        """
        Open a tab and follow its network requests, loads and exceptions.

        :param browser: the running browser.
        """
        self._browser = browser
        target = browser.command('Target.createTarget', {'url': 'about:blank'})['targetId']
        self._session = browser.command(
            'Target.attachToTarget', {'targetId': target, 'flatten': True})['sessionId']
        self._requests: Dict[str, Request] = {}
        self._exceptions: List[str] = []
        self._loaded = False
        browser.listener = self._record
        for domain in ('Page', 'Network', 'Runtime'):
            self._command(f'{domain}.enable')

    def _command(self, method: str, params: Optional[dict] = None) -> dict:
        return self._browser.command(method, params, self._session)

    def _record(self, event: dict) -> None:
        """Keep what a page's events say: requests and their ends, exceptions, the load."""
        if event.get('sessionId') != self._session:
            return
        method, params = event['method'], event['params']
        if method == 'Network.requestWillBeSent':
            if urllib.parse.urlsplit(params['request']['url']).path == BROWSER_ICON_PATH:
                return
            self._requests[params['requestId']] = Request(
                params['request']['url'], params.get('type', ''), params.get('loaderId', ''))
        elif method == 'Network.responseReceived' and params['requestId'] in self._requests:
            self._requests[params['requestId']].status = params['response']['status']
        elif method == 'Network.loadingFinished' and params['requestId'] in self._requests:
            self._requests[params['requestId']].finished = True
        elif method == 'Network.loadingFailed' and params['requestId'] in self._requests:
            request = self._requests[params['requestId']]
            request.failure, request.finished = params['errorText'], True
        elif method == 'Runtime.exceptionThrown':
            details = params['exceptionDetails']
            self._exceptions.append(details.get('exception', {}).get('description')
                                    or details['text'])
        elif method == 'Page.loadEventFired':
            self._loaded = True

    def visit(self, url: str) -> PageVisit:
        """
        Load ``url``; return what it showed once it and every request it made have ended.

        :param url: an address without a fragment (a fragment alone loads nothing).
        """
        self._requests, self._exceptions, self._loaded = {}, [], False
        navigation = self._command('Page.navigate', {'url': url})
        if 'errorText' in navigation:
            raise BrowserError(f'loading {url}: {navigation["errorText"]}')

        def requests() -> List[Request]:
            # The page's own: not a late one of the page before.
            return [request for request in self._requests.values()
                    if request.loader == navigation['loaderId']]

        try:
            self._browser.wait(lambda: self._loaded and all(
                request.finished for request in requests()))
        except BrowserError as error:
            unfinished = [request.url for request in requests() if not request.finished]
            raise BrowserError(f'loading {url}: {error}; load event: {self._loaded}, '
                               f'unfinished requests: {unfinished}') from error
        content = json.loads(self._command('Runtime.evaluate', {
            'expression': PAGE_CONTENT_SCRIPT, 'returnByValue': True})['result']['value'])
        requests = requests()
        status = next((request.status for request in requests
                       if request.kind == 'Document' and request.url == url), None)
        return PageVisit(url, status, content['title'], content['links'], content['images'],
                         content['ids'], requests, list(self._exceptions))

    def screenshot(self, path: str) -> None:
        """
        Save what the tab shows as a PNG file.

        :param path: the file to write.
        """
        data = self._command('Page.captureScreenshot', {'format': 'png'})['data']
        with open(path, 'wb') as stream:
            stream.write(base64.b64decode(data))
