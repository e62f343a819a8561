"""
Build the documentation site with rosdoc2, the tool that makes docs.ros.org's package pages.

rosdoc2 reads rosdoc2.yaml (package.xml exports it): Sphinx builds docs/ (docs/conf.py) with
the guides docs/*.md, their figures and the API of quat_ref_node/core/ from its docstrings.
autodoc imports the package from this checkout (PYTHONPATH), and rosdoc2 finds sphinx-apidoc
next to this interpreter. Nothing is fetched: the configuration has no intersphinx, and the
cross-reference folder, where rosdoc2 looks for other packages' inventories, is a new one.

The site is OUTPUT/quat_ref_node/index.html. rosdoc2's working files (the Sphinx project it
assembles, with Python files the linters would read) stay in a temporary folder, removed after
the build. ``make docs`` runs this; test/test_rosdoc2.py too, and checks the site in a
browser.

Run: python tools/build_docs.py OUTPUT
"""

import argparse
import os
import subprocess
import sys
import tempfile
from typing import List, Optional

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'quat_ref_node'


def site_index(output: str) -> str:
    """
    Return the site's landing page under ``output``.

    :param output: the folder given to this tool.
    """
    return os.path.join(output, PACKAGE, 'index.html')


def rosdoc2_command(output: str, work: str) -> List[str]:
    """
    Return the rosdoc2 command that builds the site into ``output``.

    :param output: the folder given to this tool.
    :param work: an empty folder for rosdoc2's working files.
    """
    return [sys.executable, '-m', 'rosdoc2.main', 'build', '--package-path', REPOSITORY,
            '--output-directory', output,
            '--doc-build-directory', os.path.join(work, 'build'),
            '--cross-reference-directory', os.path.join(work, 'cross_reference')]


def rosdoc2_environment() -> dict:
    """Return this process's environment with the checkout and the interpreter's tools first."""
    environment = dict(os.environ)
    environment['PATH'] = os.pathsep.join(
        [os.path.dirname(sys.executable)] + environment.get('PATH', os.defpath).split(os.pathsep))
    environment['PYTHONPATH'] = os.pathsep.join(
        [REPOSITORY] + [p for p in environment.get('PYTHONPATH', '').split(os.pathsep) if p])
    return environment


def main(argv: Optional[List[str]] = None) -> int:
    """
    Build the site; return rosdoc2's exit status.

    :param argv: the arguments; default: the command line's.
    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('output', help='a new folder (or an empty one) for the site')
    output = os.path.abspath(parser.parse_args(argv).output)
    if os.path.exists(output) and (not os.path.isdir(output) or os.listdir(output)):
        parser.error(f'output {output} exists and is not an empty folder: give a new one')
    with tempfile.TemporaryDirectory(prefix='rosdoc2-') as work:
        status = subprocess.run(rosdoc2_command(output, work), cwd=REPOSITORY,
                                env=rosdoc2_environment()).returncode
    if status == 0:
        print(f'The documentation: {site_index(output)}')
    return status


if __name__ == '__main__':
    sys.exit(main())
