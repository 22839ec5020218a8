"""The launcher's one error for launch files and launch arguments."""


class LaunchFileError(ValueError):
    """A launch file or a launch argument is wrong; the message is one line naming the file (and line)."""
