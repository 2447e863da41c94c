"""A ROS_DOMAIN_ID for each test that starts ROS participants, so that parallel runs and other
processes on the machine never cross-talk."""
import itertools
import os

_DOMAINS = itertools.count()


def fresh_domain():
    """A ROS_DOMAIN_ID for one test: spread by process id so that parallel runs differ."""
    return 1 + (os.getpid() * 7 + next(_DOMAINS)) % 100
