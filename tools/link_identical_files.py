"""
Replace identical files under a folder by hard links of one copy: the venv's duplicate libraries.

The ROS 2 wheels each vendor their own copy of the same shared libraries (libcrypto in every
``*.libs`` folder, libfastrtps under three names, since a wheel cannot hold a symbolic link):
about 60 MB of the runtime venv. Hard links keep every path pip installed; pip replaces a file
by writing a new one, so upgrading one package leaves the others' links intact.

Run: python tools/link_identical_files.py FOLDER [--min-bytes N]
"""

import argparse
import hashlib
import os
from typing import Dict, Iterator, Tuple


def regular_files(folder: str, min_bytes: int) -> Iterator[Tuple[str, os.stat_result]]:
    """
    Yield the path and status of each regular file of at least ``min_bytes`` under ``folder``.

    :param folder: the folder walked (symbolic links are not followed).
    :param min_bytes: smaller files are skipped: linking them saves little.
    """
    for root, _, names in os.walk(folder):
        for name in names:
            path = os.path.join(root, name)
            status = os.lstat(path)
            if os.path.stat.S_ISREG(status.st_mode) and status.st_size >= min_bytes:
                yield path, status


def digest(path: str) -> str:
    """
    Return the SHA-256 of a file's content.

    :param path: the file.
    """
    sha = hashlib.sha256()
    with open(path, 'rb') as stream:
        for block in iter(lambda: stream.read(1 << 20), b''):
            sha.update(block)
    return sha.hexdigest()


def link_identical(folder: str, min_bytes: int) -> int:
    """
    Hard-link every file under ``folder`` to the first with the same size, mode and content.

    :param folder: the folder.
    :param min_bytes: the smallest file considered.
    :returns: the bytes saved.
    """
    first: Dict[Tuple[int, int, str], Tuple[str, os.stat_result]] = {}
    saved = 0
    for path, status in sorted(regular_files(folder, min_bytes)):
        key = (status.st_size, status.st_mode, digest(path))
        kept = first.setdefault(key, (path, status))
        if kept[0] == path or (kept[1].st_dev, kept[1].st_ino) == (status.st_dev, status.st_ino):
            continue
        staging = path + '.link'
        os.link(kept[0], staging)
        os.replace(staging, path)  # the path always names a complete file
        saved += status.st_size
    return saved


def main() -> None:
    """Link the duplicates of the folder given; print the megabytes saved."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('folder')
    parser.add_argument('--min-bytes', type=int, default=1 << 16,
                        help='smallest file considered (default: %(default)s)')
    args = parser.parse_args()
    saved = link_identical(args.folder, args.min_bytes)
    print(f'{args.folder}: {saved / 1e6:.0f} MB of identical files hard-linked')


if __name__ == '__main__':
    main()
