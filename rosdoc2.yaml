## How rosdoc2 (the tool behind docs.ros.org's package pages) builds this package's
## documentation; package.xml exports this file. `make docs` runs it; docs/documentation.md
## says what the site holds.
type: 'rosdoc2 config'
version: 1

---

settings:
    ## sphinx-apidoc runs on the package; docs/conf.py keeps the pages of its core.
    python_source: 'quat_ref_node'
builders:
    ## Pure Python: no Doxygen builder. The Sphinx project is docs/: the guides (docs/*.md),
    ## their figures, docs/conf.py and the landing page docs/index.rst.
    - sphinx: {
        name: 'quat_ref_node',
        sphinx_sourcedir: 'docs',
        output_dir: ''
    }
