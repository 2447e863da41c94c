"""Message classes by their type names, as a bag or the topic contract spells them."""
import importlib

__all__ = ['message_class']


def message_class(type_name):
    """The rclpy message class of 'pkg/msg/Type'; ImportError or AttributeError if that
    interface package is not installed here."""
    pkg, _msg, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)
