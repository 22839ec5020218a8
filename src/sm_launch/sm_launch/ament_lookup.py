"""Where packages are: share directories and install prefixes through the ament index."""

import os

from .errors import LaunchFileError


def _complete_prefix_path():
    """An activated venv has no AMENT_PREFIX_PATH: add the interpreter's prefix (children inherit it)."""
    from sm_bag.ament import complete_prefix_path
    complete_prefix_path()


def _lookup(getter, package):
    from ament_index_python.packages import PackageNotFoundError
    _complete_prefix_path()
    try:
        return getter(package)
    except PackageNotFoundError:
        raise LookupError(f"package '{package}' not found (AMENT_PREFIX_PATH="
                          f"{os.environ.get('AMENT_PREFIX_PATH', '')!r})") from None


def ament_share(package):
    from ament_index_python.packages import get_package_share_directory
    return _lookup(get_package_share_directory, package)


def ament_prefix(package):
    from ament_index_python.packages import get_package_prefix
    return _lookup(get_package_prefix, package)



def find_launch_file(package, file_name, package_share=None):
    """``share/<package>/launch/<file_name>``, else the first ``share/<package>/**/<file_name>`` (as ros2 launch)."""
    try:
        share = (package_share or ament_share)(package)
    except LookupError as exc:
        raise LaunchFileError(exc.args[0]) from None
    direct = os.path.join(share, 'launch', file_name)
    if os.path.isfile(direct):
        return direct
    for root, _dirs, files in sorted(os.walk(share, followlinks=True)):
        if file_name in files:
            return os.path.join(root, file_name)
    raise LaunchFileError(f"file '{file_name}' not found in package '{package}' ({share})")
