"""launch_ros.actions.Node as a record of its arguments (package, executable, name, namespace,
parameters, remappings, arguments, ...), so a check can start what it describes."""


class Node:
    def __init__(self, **kwargs):
        self.kwargs = kwargs
