"""The runtime every process of the workspace runs on (see the modules)."""
