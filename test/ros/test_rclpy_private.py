"""The private rclpy API in one module, checked against the rclpy it was written for."""
import types

import pytest

from exo_rmrctc.ros import rclpy_private


def test_the_rclpy_here_is_the_one_it_was_written_for():
    assert rclpy_private.rclpy_version()[:2] == rclpy_private.WRITTEN_FOR


def test_a_missing_private_name_fails_at_import_naming_it(monkeypatch):
    monkeypatch.setattr(rclpy_private, '_rclpy', types.SimpleNamespace(WaitSet=object))
    with pytest.raises(ImportError, match='Subscription, RCLError'):
        rclpy_private._check()


def test_another_rclpy_version_warns(monkeypatch):
    monkeypatch.setattr(rclpy_private, 'rclpy_version', lambda: (8, 0, 2))
    with pytest.warns(RuntimeWarning, match='rclpy 8.0.2'):
        rclpy_private._check()
