"""The node graph as data: each node once, with what it publishes, takes and offers.

`exo-rmrctc run`'s launcher starts GRAPH's nodes and waits for their endpoints and start
services; a container builds its nodes from here and hands the topics they publish to each
other over in-process; the command line finds here which nodes reset the e-stop. Nothing
here imports ROS: a node is named by its module and class.
"""
from dataclasses import dataclass
import importlib

from exo_rmrctc.io import topics

__all__ = ['NodeSpec', 'GRAPH', 'TOOLS', 'node', 'graph_names', 'expected_endpoints',
           'optional_of', 'start_services', 'offering', 'bus_topics', 'close_order', 'publishers',
           'topic_table', 'startup_line', 'PARENT_ENV']

# The launcher's pid, in the environment of every node process it starts: a node whose
# parent is no longer that process stops (ros/run.py, ParentWatch) instead of running on as
# an orphan in its session of its own, holding the domain and a growing bag.
PARENT_ENV = 'EXO_RMRCTC_PARENT_PID'


@dataclass(frozen=True)
class NodeSpec:
    """One node: its name (also its executable, `ros2 run exo_rmrctc <name>`, and its module
    exo_rmrctc.nodes.<name>), its Node subclass, the contract topics it takes, the services
    it offers (topics.SERVICES, under ~/), and whether a container closes it before the
    others. What it publishes is the contract's (topics.Topic.publishers). driver_optional:
    the topics and services of its own that a real driver in its place need not have
    (only a simulator has them): the launcher does not wait for them when the node runs
    elsewhere (--remote). waits_for: what it waits for once up, in order, as its start-up
    line says (startup_line)."""

    name: str
    cls: str
    role: str
    subscribes: tuple = ()
    services: tuple = ()
    closes_first: bool = False
    driver_optional: tuple = ()
    waits_for: tuple = ()

    @property
    def publishes(self):
        """The contract topics this node publishes."""
        return tuple(t.name for t in topics.TOPICS if self.name in t.publishers
                     or (topics.EVERY_NODE in t.publishers and self in GRAPH))

    @property
    def module(self):
        return f'exo_rmrctc.nodes.{self.name}'

    def load(self):
        """The Node subclass (imports rclpy)."""
        return getattr(importlib.import_module(self.module), self.cls)


# how a node's start-up line names its ~/start, and who calls it for nodes started by hand
_START_CALL = f'~/{topics.START} (`exo-rmrctc start`, or `exo-rmrctc run`)'

# `exo-rmrctc run` starts these, and calls their start services in this order
GRAPH = (
    NodeSpec('recorder', 'Recorder', 'every topic of the contract into an MCAP bag',
             subscribes=tuple(t.name for t in topics.TOPICS)),
    NodeSpec('plant_simulator', 'PlantSimulator', 'the emulated leg: /joint_states at the '
             'base rate (lockstep: the clock master)',
             subscribes=(topics.COMMANDS, topics.JOINT_COMMANDS, topics.ESTOP,
                         topics.HEARTBEAT, topics.LIVENESS),
             services=(topics.START, topics.RESET_ESTOP),
             # the leg stops before what controls it: closing the others one by one outlasts
             # the watchdogs on a loaded host, and a plant still stepping then would end the
             # bag with uncontrolled steps under the safe torque
             closes_first=True,
             # a driver publishes /joint_states and /diagnostics, and runs on its own; the
             # simulator's ground truth, its URDF and its brakes are its own
             # (and the two liveness counts, which only a driver behind a controller_manager
             # needs: one that takes the commands itself times them out directly)
             driver_optional=(topics.FRICTION, topics.ROBOT_DESCRIPTION, topics.START,
                              topics.DRIVER_LIVENESS, topics.LIVENESS),
             waits_for=(_START_CALL, topics.COMMANDS)),
    NodeSpec('joint_controller', 'JointControllerNode', 'loop 2: the fast PID of Eq 54',
             subscribes=(topics.JOINT_STATES, topics.MODEL_STATE, topics.ESTOP,
                         topics.DRIVER_LIVENESS),
             services=(topics.RESET_ESTOP, *topics.SET_MODE),
             waits_for=(topics.JOINT_STATES, topics.MODEL_STATE)),
    NodeSpec('model_node', 'ModelNode', 'loop 1: the reference model at the model rate',
             subscribes=(topics.REFERENCE, topics.MODEL_RESTART),
             waits_for=(topics.REFERENCE,)),
    NodeSpec('trajectory_publisher', 'TrajectoryPublisher', 'the reference trajectory',
             subscribes=(topics.CLOCK,), services=(topics.START,), waits_for=(_START_CALL,)),
)
# nodes that are not part of the graph's run (the player republishes a bag's topics as they
# were recorded, through DDS, never on a container's bus)
TOOLS = (
    NodeSpec('player', 'Player', 'replays a bag with its timing'),
    # `exo-rmrctc run --live` adds it to the graph's container (docs/viewing.md)
    NodeSpec('live_view', 'LiveView', 'every topic of the contract, live, to Foxglove',
             subscribes=tuple(t.name for t in topics.TOPICS)),
    # a real driver in the plant's seat (its ROS name is plant_simulator's): CiA 402 drives
    # over CANopen (docs/canopen.md)
    NodeSpec('canopen_driver', 'CanopenDriver', "the leg's CiA 402 drives over CANopen, in "
             "the plant's seat", subscribes=(topics.COMMANDS, topics.ESTOP, topics.HEARTBEAT,
                                             topics.LIVENESS),
             services=(topics.START, topics.RESET_ESTOP)),
)


def node(name):
    """The NodeSpec of a node of GRAPH or TOOLS; ValueError naming the known ones."""
    for spec in GRAPH + TOOLS:
        if spec.name == name:
            return spec
    raise ValueError(f'node must be one of {sorted(s.name for s in GRAPH + TOOLS)} '
                     f'(node: {name!r})')


def startup_line(spec, domain_id):
    """The line a node logs once it is up: its domain and what it waits for."""
    waits = ', then '.join(spec.waits_for)
    return f'up in domain {domain_id}' + (f'; waits for {waits}' if waits else '')


def graph_names():
    return tuple(spec.name for spec in GRAPH)


def expected_endpoints(carried=lambda topic: True, remote=()):
    """{topic: (publishers, subscribers)} of a connected graph: every topic a node of the
    graph publishes, counted over GRAPH, for the topics that `carried(topic)` says the
    schedule uses, less those only a simulator has of the nodes in `remote` (a driver may
    run in their place: NodeSpec.driver_optional)."""
    optional = optional_of(remote)
    out = {}
    for spec in GRAPH:
        for topic in spec.publishes:
            if carried(topic) and topic not in out and topic not in optional:
                out[topic] = (sum(topic in s.publishes for s in GRAPH),
                              sum(topic in s.subscribes for s in GRAPH))
    return out


def optional_of(remote):
    """The topics, and start services (fully qualified), that the nodes in `remote` need
    not have (NodeSpec.driver_optional)."""
    out = set()
    for name in remote:
        spec = node(name)
        out |= {t for t in spec.driver_optional if t != topics.START}
        if topics.START in spec.driver_optional:
            out.add(f'/{spec.name}/{topics.START}')
    return out


def start_services():
    """The graph's start services, fully qualified, in the order the launcher calls them."""
    return tuple(f'/{spec.name}/{topics.START}' for spec in GRAPH
                 if topics.START in spec.services)


def offering(service):
    """The names of the graph's nodes that offer a service of topics.SERVICES."""
    return tuple(spec.name for spec in GRAPH if service in spec.services)


def bus_topics(names):
    """The topics the named nodes of one container hand each other over in-process: those
    they publish that the contract carries as serialized bytes (topics.Topic.bus)."""
    return {t for name in names for t in node(name).publishes if topics.by_name(t).bus}


def close_order(names):
    """The order in which a container closes its nodes (started in `names`' order): those
    that close first (the plant), then the rest in the reverse of their start."""
    return sorted(reversed(list(names)), key=lambda n: not node(n).closes_first)


def publishers(topic):
    """Who publishes a topic of the contract, as the README's table says it."""
    who = 'every node' if topics.EVERY_NODE in topic.publishers else ', '.join(
        topic.publishers)
    return ' '.join(part for part in (who, topic.publisher_note) if part)


def topic_table():
    """The README's topic table, in markdown, from the contract."""
    lines = ['| topic | type | publisher | rate | QoS | fields | units |',
             '|---|---|---|---|---|---|---|']
    for t in topics.TOPICS:
        lines.append(f'| `{t.name}` | `{t.type}` | {publishers(t)} | {t.rate} | {t.qos} | '
                     f'{t.fields_text()} | {t.units_text()} |')
    return '\n'.join(lines)
