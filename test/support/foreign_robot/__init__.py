"""The foreign-robot test's Panda controller: its numpy core and its node process."""
