"""A plugin module that calls sys.exit() on import: it must not end the process using ocpkit."""

import sys

sys.exit("ocpkit_plugin_broken.exits calls sys.exit() on import")
