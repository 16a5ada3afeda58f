from replearn.controllers.base import Controller, Task
from replearn.controllers.registry import controller_classes, make_controller

__all__ = ["Controller", "Task", "controller_classes", "make_controller"]
