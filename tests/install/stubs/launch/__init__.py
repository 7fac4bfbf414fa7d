"""A stand-in for ROS 2's `launch` package (absent here): LaunchDescription records its actions."""


class LaunchDescription:
    def __init__(self, actions=None):
        self.actions = list(actions or [])

    def add_action(self, action):
        self.actions.append(action)
