"""
Sphinx configuration of the documentation site, as rosdoc2 builds it (rosdoc2.yaml).

rosdoc2 copies this folder next to the pages that sphinx-apidoc wrote for the package, runs
this file from its own conf.py and then adds its settings (the theme, autodoc, MyST for the
Markdown guides). The site holds the guides (docs/*.md) with their figures, the API of the core
(quat_ref_node/core/) from its docstrings, and the package's license, changelog and
package.xml. autodoc imports the package: it must be installed or on PYTHONPATH (``make docs``
puts the checkout there).
"""

import os
from typing import List

from sphinx.application import Sphinx

# The build reads from no other host: no intersphinx (rosdoc2 would add the extension and map
# the inventories of the other packages it finds).
rosdoc2_settings = {
    'enable_intersphinx': False,
    'automatically_extend_intersphinx_mapping': False,
}

root_doc = 'index'
source_suffix = {'.rst': 'restructuredtext', '.md': 'markdown'}
html_theme = 'sphinx_rtd_theme'
# A link to a heading of a guide names it by the anchor the repository's web view gives it
# (lower case, '-' for spaces; docs/*.md are read there too): MyST makes the same.
myst_heading_anchors = 6
# Each object once, on the page of the module that defines it (a package's __all__ names
# objects of its modules again).
autodoc_default_options = {'ignore-module-all': True}

#: The package whose API pages the site keeps; sphinx-apidoc wrote a page for every module.
API_ROOT = 'quat_ref_node.core'
# Sphinx reads this file in the folder it builds. Left out: the API pages of the other layers
# (ROS nodes, CLI, formats); rosdoc2's page of the README, whose links point at the
# repository's files (docs/*.md: here they are pages at other paths); and its copies of the
# standard documents, which the pages of the license, changelog and package.xml include.
exclude_patterns = [
    'modules.rst', '__readme_include.rst', 'standard_docs/README.rst', 'standard_docs/original',
] + sorted(
    name for name in os.listdir('.')
    if name.startswith('quat_ref_node') and name.endswith('.rst')
    and name != API_ROOT + '.rst' and not name.startswith(API_ROOT + '.'))

#: The line of docs/index.rst that stands for the guides, one entry per docs/*.md.
GUIDES = '   @guides@'


def list_guides(app: Sphinx, docname: str, source: List[str]) -> None:
    """
    Put every Markdown guide of the folder into the landing page's table of contents.

    :param app: the Sphinx application.
    :param docname: the page read.
    :param source: its text, one string, replaced in place.
    """
    if docname != root_doc:
        return
    guides = sorted(os.path.splitext(name)[0] for name in os.listdir(app.srcdir)
                    if name.endswith('.md'))
    source[0] = source[0].replace(GUIDES, '\n'.join('   ' + guide for guide in guides))


def setup(app: Sphinx) -> None:
    """
    Connect the guides' table of contents.

    :param app: the Sphinx application.
    """
    app.connect('source-read', list_guides)
