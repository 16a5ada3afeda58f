from replearn.controllers.base import Controller, Task
from replearn.controllers.registry import (
    controller_class,
    controller_classes,
    make_controller,
    register,
)

__all__ = [
    "Controller",
    "Task",
    "controller_class",
    "controller_classes",
    "make_controller",
    "register",
]
