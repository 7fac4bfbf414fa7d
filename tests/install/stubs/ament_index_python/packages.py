"""get_package_share_directory as ament_index_python finds it: the first AMENT_PREFIX_PATH
entry with the package's marker in share/ament_index/resource_index/packages/."""

import os


class PackageNotFoundError(KeyError):
    pass


def get_package_share_directory(name):
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and os.path.exists(os.path.join(prefix, "share", "ament_index", "resource_index", "packages", name)):
            return os.path.join(prefix, "share", name)
    raise PackageNotFoundError(f"package '{name}' not found on AMENT_PREFIX_PATH")
