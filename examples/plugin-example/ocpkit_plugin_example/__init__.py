"""An example external ocpkit plugin (see README.md).

Importing this package imports nothing heavy: ocpkit loads each entry point
lazily, only when its name is used or listed.
"""

__version__ = "0.1.0"
