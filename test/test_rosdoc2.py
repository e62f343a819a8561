"""
rosdoc2 builds the documentation site, and a real browser finds it whole.

The build (once for the module, by tools/build_docs.py as ``make docs`` runs it) passes
without a Sphinx warning: each is a broken link, a missing figure or a docstring docutils
cannot read. The site has a page per guide (docs/*.md), shows every figure of docs/, and has
the API pages of the core and of nothing else. Then headless Chromium (site_browser.py) loads
every page reachable from the landing page, served on 127.0.0.1: each page and every file it
needs loads without an error, each image decodes (natural width > 0), each link inside the
site reaches a page or file that exists and its ``#fragment`` an id of that page, no page throws,
and no request goes to another host. Links to other hosts are listed, not followed.
"""

import glob
import os
import shutil
import subprocess
import sys
import time
from typing import Dict, List, Set, Tuple
from urllib.parse import unquote, urldefrag, urlsplit
import urllib.request

from child_process import child_report
import pytest
import site_browser

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD_DOCS = os.path.join(REPOSITORY, 'tools', 'build_docs.py')
DOCS = os.path.join(REPOSITORY, 'docs')
CORE = os.path.join(REPOSITORY, 'quat_ref_node', 'core')
#: The bound on the build, s (it takes about 40 s).
BUILD_TIMEOUT_S = 600
#: What the build's log says of a problem (Sphinx's warnings, docutils' errors).
PROBLEM_MARKS = ('WARNING:', 'ERROR:', 'CRITICAL:', 'SEVERE:')
#: How tools/build_docs.py's last line starts, before the landing page's path.
LANDING_PAGE_LINE = 'The documentation: '
#: How to install the browser, where it is missing.
CHROMIUM_MISSING = ('the documentation check needs Chromium, which is not installed: as root, '
                    'apt-get update && apt-get install -y chromium (make test does it)')


@pytest.fixture(scope='module')
def site(tmp_path_factory) -> Dict[str, object]:
    """Build the site once; return its folder, the build's log and how long it took, s."""
    output = str(tmp_path_factory.mktemp('rosdoc2') / 'site')
    started = time.monotonic()
    built = subprocess.run([sys.executable, BUILD_DOCS, output], capture_output=True,
                           text=True, timeout=BUILD_TIMEOUT_S)
    seconds = time.monotonic() - started
    assert built.returncode == 0, child_report(built)
    # The tool's last line says where the landing page is.
    index = built.stdout.splitlines()[-1].removeprefix(LANDING_PAGE_LINE)
    assert os.path.isfile(index) and index.startswith(output), built.stdout[-2000:]
    return {'root': os.path.dirname(index), 'log': built.stdout + built.stderr,
            'seconds': seconds}


def guides() -> List[str]:
    """Return the names of the guides, docs/*.md without the suffix."""
    return sorted(os.path.splitext(os.path.basename(path))[0]
                  for path in glob.glob(os.path.join(DOCS, '*.md')))


def core_modules() -> List[str]:
    """Return the dotted name of every module and package of the core."""
    names = []
    for root, folders, files in os.walk(CORE):
        folders[:] = [folder for folder in folders if folder != '__pycache__']
        package = os.path.relpath(root, os.path.dirname(os.path.dirname(CORE))).replace(
            os.sep, '.')
        names += [package if name == '__init__.py' else f'{package}.{name[:-3]}'
                  for name in files if name.endswith('.py')]
    return sorted(names)


def test_rosdoc2_builds_the_site_without_a_warning(site):
    """No warning, and rosdoc2 says it ran Sphinx on the package (not a stand-in build)."""
    print(f'rosdoc2 built the site in {site["seconds"]:.1f} s')
    problems = [line for line in site['log'].splitlines()
                if any(mark in line for mark in PROBLEM_MARKS)]
    assert problems == []
    assert "sphinx_build exited with return code '0'" in site['log']
    assert 'Running sphinx-apidoc' in site['log']


def test_the_site_has_every_guide_figure_and_core_module_and_no_other_api(site):
    """A page per guide and per core module, every docs/*.png, no page of another layer."""
    pages = set(os.listdir(site['root']))
    assert [name for name in guides() if f'{name}.html' not in pages] == []
    assert [name for name in core_modules() if f'{name}.html' not in pages] == []
    assert sorted(name for name in pages if name.startswith('quat_ref_node.')) == sorted(
        f'{name}.html' for name in core_modules())
    figures = sorted(os.path.basename(path) for path in glob.glob(os.path.join(DOCS, '*.png')))
    assert [name for name in figures
            if not os.path.isfile(os.path.join(site['root'], '_images', name))] == []
    with open(os.path.join(site['root'], 'quat_ref_node.core.algebra.rotation.html'),
              encoding='utf-8') as stream:
        rotation = stream.read()
    # The docstrings are there, their reST fields rendered as parameters.
    assert 'Return the Hamilton product' in rotation and 'Parameters' in rotation


class Crawl:
    """What the browser met on every page reachable from the landing page."""

    def __init__(self, origin: str) -> None:
        """
        Start empty.

        :param origin: the loopback server's ``http://127.0.0.1:PORT``.
        """
        self.origin = origin
        self.visits: Dict[str, site_browser.PageVisit] = {}
        #: ``(page, target, fragment)`` of each link inside the site.
        self.references: List[Tuple[str, str, str]] = []
        #: Links to other hosts or schemes: listed, not followed.
        self.external: Set[str] = set()
        #: Files inside the site that are not pages (page sources), and their HTTP status.
        self.files: Dict[str, int] = {}


def file_status(url: str) -> int:
    """Return the loopback server's HTTP status for ``url`` (no proxy)."""
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    try:
        with opener.open(urllib.request.Request(url, method='HEAD'), timeout=30) as answer:
            return answer.status
    except urllib.error.HTTPError as error:
        return error.code


def crawl_site(tab: site_browser.Tab, origin: str) -> Crawl:
    """
    Load every page reachable from the landing page; follow links inside the site only.

    :param tab: the browser's tab.
    :param origin: the loopback server's ``http://127.0.0.1:PORT``.
    """
    crawl = Crawl(origin)
    queue = [f'{origin}/index.html']
    while queue:
        url = queue.pop(0)
        if url in crawl.visits:
            continue
        visit = crawl.visits[url] = tab.visit(url)
        if visit.status != 200:
            continue
        for link in visit.links:
            target, fragment = urldefrag(link)
            if not target.startswith(origin + '/'):
                crawl.external.add(link)
                continue
            crawl.references.append((url, target, fragment))
            if urlsplit(target).path.endswith(('.html', '/')):
                queue.append(target)
            elif target not in crawl.files:
                crawl.files[target] = file_status(target)
    return crawl


def browse(root: str, folder: str, screenshot: bool = False) -> Crawl:
    """
    Crawl the site in ``root`` in headless Chromium, served on 127.0.0.1.

    :param root: the site's folder, with its ``index.html``.
    :param folder: a new folder for the browser's profile and log (and the screenshot).
    :param screenshot: also save the landing page as ``index.png`` in ``folder``.
    """
    executable = shutil.which('chromium')
    if executable is None:
        pytest.fail(CHROMIUM_MISSING)
    server = site_browser.SiteServer(root)
    browser = site_browser.Browser(executable, os.path.join(folder, 'profile'),
                                   os.path.join(folder, 'chromium.log'))
    try:
        tab = site_browser.Tab(browser)
        crawl = crawl_site(tab, server.origin)
        if screenshot:
            tab.visit(f'{server.origin}/index.html')
            tab.screenshot(os.path.join(folder, 'index.png'))
    finally:
        browser.close()
        server.close()
    return crawl


def problems(crawl: Crawl) -> Dict[str, list]:
    """
    Return what is wrong with the crawled site, by kind (an empty list: nothing).

    :param crawl: what the browser met.
    """
    visits = crawl.visits.items()
    images = [(url, image) for url, visit in visits for image in visit.images]
    broken_links = []
    for page, target, fragment in crawl.references:
        if target in crawl.files:
            continue
        visit = crawl.visits[target]
        if visit.status != 200 or fragment and unquote(fragment) not in visit.ids:
            broken_links.append((page, target, fragment))
    return {
        'pages not loaded': [(url, visit.status) for url, visit in visits if visit.status != 200],
        'requests failed': [(url, request.url, request.status, request.failure)
                            for url, visit in visits for request in visit.requests
                            if request.failure or (request.status or 0) >= 400],
        'exceptions': [(url, visit.exceptions) for url, visit in visits if visit.exceptions],
        'files missing': [(url, status) for url, status in crawl.files.items() if status != 200],
        'images broken': [(url, image['src']) for url, image in images
                          if not (image['complete'] and image['width'] > 0)],
        'links broken': broken_links,
        'requests to other hosts': sorted({
            (url, request.url) for url, visit in visits for request in visit.requests
            if not request.url.startswith((crawl.origin + '/', 'data:'))}),
    }


@pytest.fixture(scope='module')
def crawl(site, tmp_path_factory) -> Crawl:
    """Crawl the built site; save a screenshot of the landing page."""
    folder = str(tmp_path_factory.mktemp('chromium'))
    started = time.monotonic()
    result = browse(site['root'], folder, screenshot=True)
    print(f'crawled {len(result.visits)} pages in {time.monotonic() - started:.1f} s '
          f'({len(result.references)} links inside the site, {len(result.files)} files that '
          f'are not pages, {sum(len(v.images) for v in result.visits.values())} images); '
          f'screenshot {os.path.join(folder, "index.png")}')
    return result


@pytest.fixture(scope='module')
def site_problems(crawl) -> Dict[str, list]:
    """Return what is wrong with the built site."""
    return problems(crawl)


def test_every_page_and_every_file_it_needs_loads(site_problems):
    """Every page: HTTP 200, each of its requests answered without error, no exception."""
    for kind in ('pages not loaded', 'requests failed', 'exceptions', 'files missing'):
        assert (kind, site_problems[kind]) == (kind, [])


def test_every_image_decodes_and_every_figure_is_shown(crawl, site_problems):
    """Each image has loaded and has a natural width; each docs/*.png is one of them."""
    assert site_problems['images broken'] == []
    shown = {os.path.basename(urlsplit(image['src']).path)
             for visit in crawl.visits.values() for image in visit.images}
    figures = {os.path.basename(path) for path in glob.glob(os.path.join(DOCS, '*.png'))}
    assert figures - shown == set()


def test_every_link_inside_the_site_reaches_a_page_and_its_fragment(site_problems):
    """Each link's page was loaded (HTTP 200) or is a file there; each fragment is an id."""
    assert site_problems['links broken'] == []


def test_the_crawl_reached_every_guide_and_api_page(crawl):
    """The landing page leads to every guide and every core module's page."""
    reached = {os.path.basename(urlsplit(url).path) for url in crawl.visits}
    expected = {f'{name}.html' for name in guides() + core_modules()}
    assert expected - reached == set()


def test_no_request_leaves_the_loopback_server(crawl, site_problems):
    """Pages load only from the loopback server; links elsewhere are listed, not followed."""
    assert site_problems['requests to other hosts'] == []
    print('not followed (other hosts):\n' + '\n'.join(sorted(crawl.external)))
    assert crawl.external and all(
        urlsplit(link).hostname != '127.0.0.1' for link in crawl.external)


#: A site with one of each fault; ``example.invalid`` can never resolve (RFC 2606).
FAULTY_PAGES = {
    'index.html': """<!DOCTYPE html><html><head><title>faults</title></head><body>
<a href="second.html#here">fine</a> <a href="second.html#nowhere">no such id</a>
<a href="missing.html">no such page</a> <a href="_sources/missing.txt">no such file</a>
<a href="https://example.invalid/">elsewhere</a>
<img src="figure.png" alt="fine"> <img src="absent.png" alt="no such file">
<img src="not_an_image.png" alt="not an image">
<img src="https://example.invalid/figure.png" alt="another host">
<script>throw new Error('thrown by the page');</script></body></html>""",
    'second.html': '<!DOCTYPE html><html><body><h1 id="here">here</h1></body></html>',
    'not_an_image.png': 'text',
}


def test_a_broken_link_a_missing_image_and_a_request_elsewhere_are_caught(tmp_path):
    """Each kind of fault of a small hand-made site is found, and the fine parts are not."""
    root = tmp_path / 'site'
    root.mkdir()
    for name, text in FAULTY_PAGES.items():
        (root / name).write_text(text, encoding='utf-8')
    shutil.copy(glob.glob(os.path.join(DOCS, '*.png'))[0], root / 'figure.png')
    (tmp_path / 'browser').mkdir()
    crawl = browse(str(root), str(tmp_path / 'browser'))
    found = problems(crawl)
    index, origin = f'{crawl.origin}/index.html', crawl.origin
    assert found['pages not loaded'] == [(f'{origin}/missing.html', 404)]
    assert found['files missing'] == [(f'{origin}/_sources/missing.txt', 404)]
    assert sorted(found['links broken']) == [(index, f'{origin}/missing.html', ''),
                                             (index, f'{origin}/second.html', 'nowhere')]
    assert sorted(src for _, src in found['images broken']) == [
        f'{origin}/absent.png', f'{origin}/not_an_image.png',
        'https://example.invalid/figure.png']
    assert sorted(url for _, url, _, _ in found['requests failed']) == [
        f'{origin}/absent.png', f'{origin}/missing.html', 'https://example.invalid/figure.png']
    assert found['requests to other hosts'] == [(index, 'https://example.invalid/figure.png')]
    assert [(url, len(exceptions)) for url, exceptions in found['exceptions']] == [(index, 1)]
    assert 'thrown by the page' in found['exceptions'][0][1][0]
    assert crawl.external == {'https://example.invalid/'}
