"""
A test helper: a file object whose ``write`` a test redefines, everything else the file's.

Imported by the CLI robustness tests; not a test module itself.
"""


class WrappedFile:
    """Wrap an open file: subclasses redefine :meth:`write`; ``with`` closes the file."""

    def __init__(self, stream) -> None:
        """Wrap ``stream``."""
        self._stream = stream

    def write(self, data):
        """Write to the file."""
        return self._stream.write(data)

    def __getattr__(self, name):
        """Everything else is the file's."""
        return getattr(self._stream, name)

    def __enter__(self):
        """Return this wrapper."""
        return self

    def __exit__(self, *exc_info):
        """Close the file."""
        self._stream.close()
