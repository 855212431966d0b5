"""A plugin module that fails on import (as a plugin with a missing dependency would)."""

raise RuntimeError("ocpkit_plugin_broken.raises is broken on purpose (simulated missing dependency)")
