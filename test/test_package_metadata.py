"""The package's metadata agrees with itself: package.xml, setup.py, LICENSE and CHANGELOG.rst."""

import hashlib
import os
import subprocess
import sys

from catkin_pkg.changelog import get_changelog_from_path
from catkin_pkg.package import parse_package
import quat_ref_node

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: SHA-256 of the Apache License 2.0 as the Apache Software Foundation publishes it
#: (LICENSE-2.0.txt, 202 lines, with the appendix on how to apply it).
APACHE_2_0_SHA256 = 'cfc7749b96f63bd31c3c42b5c471bf756814053e847c10f3eb003417bc523d30'


def package():
    """Return package.xml parsed and validated as format 3 by catkin_pkg (as colcon does)."""
    parsed = parse_package(os.path.join(REPOSITORY, 'package.xml'))
    parsed.validate()
    return parsed


def setup_metadata():
    """Return name, version, maintainer, its e-mail and the license that setup.py declares."""
    fields = ('--name', '--version', '--maintainer', '--maintainer-email', '--license')
    shown = subprocess.run([sys.executable, 'setup.py', *fields], cwd=REPOSITORY,
                           capture_output=True, text=True, check=True, timeout=120)
    return shown.stdout.splitlines()[-len(fields):]


def test_license_file_is_the_apache_2_0_text_package_xml_names():
    """LICENSE holds the full standard Apache-2.0 text, the license package.xml declares."""
    with open(os.path.join(REPOSITORY, 'LICENSE'), 'rb') as stream:
        assert hashlib.sha256(stream.read()).hexdigest() == APACHE_2_0_SHA256
    parsed = package()
    assert [str(name) for name in parsed.licenses] == ['Apache-2.0']
    assert parsed.licenses[0].file == 'LICENSE'


def test_setup_py_declares_what_package_xml_declares():
    """Name, version, maintainer, e-mail and license are the same in both files."""
    parsed = package()
    maintainer = parsed.maintainers[0]
    assert len(parsed.maintainers) == 1 and maintainer.email
    assert setup_metadata() == [parsed.name, parsed.version, maintainer.name, maintainer.email,
                                'Apache-2.0']
    assert quat_ref_node.__version__ == parsed.version


def test_changelog_starts_with_the_current_version():
    """CHANGELOG.rst parses as catkin's changelogs do; its newest section is package.xml's."""
    path = os.path.join(REPOSITORY, 'CHANGELOG.rst')
    with open(path, encoding='utf-8') as stream:
        assert stream.read().splitlines()[1] == 'Changelog for package ' + package().name
    versions = list(get_changelog_from_path(path).foreach_version())
    version, date, entries = versions[0]
    assert version == package().version
    assert date.strftime('%Y-%m-%d') == '2026-12-16'
    (bullets,) = list(entries)  # one bullet list, as catkin_generate_changelog writes it
    assert len(bullets.bullets) >= 5
