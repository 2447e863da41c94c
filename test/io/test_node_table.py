"""The node graph as data (io/node_table.py): what the launcher, the container and the command line
read of it."""
import pytest

from exo_rmrctc.io import node_table
from exo_rmrctc.io import topics


def test_every_node_is_its_modules_class_and_knows_its_spec():
    for spec in node_table.GRAPH + node_table.TOOLS:
        cls = spec.load()
        assert cls.SPEC is spec, spec.name
    with pytest.raises(ValueError, match='node must be one of'):
        node_table.node('elbow_driver')


def test_a_connected_graph_has_every_endpoint_the_table_declares():
    realtime = node_table.expected_endpoints(lambda t: t != topics.CLOCK)
    assert realtime[topics.JOINT_STATES] == (1, 2)         # the controller and the recorder
    assert realtime[topics.COMMANDS] == (1, 2)             # the plant and the recorder
    assert realtime[topics.MODEL_STATE] == (1, 2)
    assert realtime[topics.REFERENCE] == (1, 2)
    assert realtime[topics.FRICTION] == (1, 1)             # the recorder alone
    assert realtime[topics.DIAGNOSTICS] == (5, 1)          # every node
    assert topics.CLOCK not in realtime and topics.ESTOP not in realtime   # no publisher
    assert node_table.expected_endpoints()[topics.CLOCK] == (1, 2)   # lockstep: the trajectory


def test_start_services_reset_services_and_the_bus():
    assert node_table.start_services() == ('/plant_simulator/start', '/trajectory_publisher/start')
    assert node_table.offering(topics.RESET_ESTOP) == ('plant_simulator', 'joint_controller')
    assert node_table.bus_topics(node_table.graph_names()) == {
        topics.JOINT_STATES, topics.COMMANDS, topics.REFERENCE, topics.MODEL_STATE,
        topics.MODEL_RESTART, topics.FRICTION, topics.CLOCK, topics.LIVENESS,
        topics.DRIVER_LIVENESS}
    assert all(topics.service(s) for spec in node_table.GRAPH for s in spec.services)


def test_a_container_closes_the_plant_first_then_the_rest_in_reverse_of_their_start():
    # the plant's loop must stop before its controller and reference model go: a loaded host
    # closes one node after another more slowly than the watchdogs wait
    assert node_table.close_order(node_table.graph_names()) == [
        'plant_simulator', 'trajectory_publisher', 'model_node', 'joint_controller', 'recorder']
