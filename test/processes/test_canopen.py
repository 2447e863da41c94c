"""The CANopen driver in the plant's seat, against the emulated drives: the graph tracks
through the bus, a drive fault gives the safe torque on every joint and is named, and
`exo-rmrctc estop reset` brings the drives back to operation enabled (docs/canopen.md)."""
import pathlib
import subprocess
import sys
import time

from conftest import node_command
import numpy as np
import pytest
import yaml

from exo_rmrctc.analysis.report import last_diagnostics
from exo_rmrctc.config import packaged
from exo_rmrctc.core.params import load_config
from exo_rmrctc.io.run_reader import read_run

pytestmark = [pytest.mark.process, pytest.mark.flaky(reruns=1, reruns_delay=2)]
ROOT = pathlib.Path(__file__).resolve().parents[2]
FAULT_AT_S = 3.0


def _files(tmp_path, domain):
    """The graph's parameters at the bus's rate and a CANopen file on this test's own ports."""
    params = tmp_path / 'params.yaml'
    params.write_text(load_config([packaged('realistic.yaml'), packaged('canopen_500hz.yaml')],
                                  {'/**': {'scenario': 'simultaneous'}}).to_yaml())
    doc = yaml.safe_load((ROOT / 'config' / 'canopen.yaml').read_text())
    body = doc['canopen_driver']['ros__parameters']
    for i, bus in enumerate(body['buses']):
        body[bus]['port'] = 40000 + 20 * domain + i
    for joint in load_config()['/**']['joints']:
        body[joint]['eds'] = str(ROOT / 'config' / 'exo_drive.eds')
    canopen = tmp_path / 'canopen.yaml'
    canopen.write_text(yaml.safe_dump(doc))
    return params, canopen


def _wait_for(path, text, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return True
        time.sleep(0.2)
    return False


def _graph_with(fault, tmp_path, ros_env, processes):
    """The graph run 8 s through the driver and the emulated drives, one fault injected
    FAULT_AT_S after the brakes let go: (its bag's run, bag, parameters, the driver's log,
    the emulator's log)."""
    params, canopen = _files(tmp_path, int(ros_env['ROS_DOMAIN_ID']))
    emulator_log, driver_log = tmp_path / 'emulator.log', tmp_path / 'driver.log'
    processes([sys.executable, '-m', 'exo_rmrctc.nodes.drive_emulator', '--canopen',
               str(canopen), '--graph-config', str(params), '--fault', fault], ros_env,
              emulator_log)
    assert _wait_for(emulator_log, 'waiting for the driver'), emulator_log.read_text()
    processes(node_command('canopen_driver', '--params-file', str(params), '-p',
                           f'canopen_config:={canopen}'), ros_env, driver_log)
    assert _wait_for(driver_log, 'drives configured and started'), driver_log.read_text()
    bag = tmp_path / 'run.mcap'
    run = subprocess.run(
        [sys.executable, '-m', 'exo_rmrctc.cli', 'run', '--remote', 'plant_simulator',
         '--config', str(params), '--duration', '8', '--bag', str(bag), '--no-figures',
         '--domain-id', ros_env['ROS_DOMAIN_ID']],
        env=ros_env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert 'Traceback' not in driver_log.read_text() + emulator_log.read_text()
    # the state machine reached operation enabled and the leg moved: the brakes let go
    assert 'brakes released' in emulator_log.read_text()
    result = read_run(bag)
    assert (np.abs(result.qd).max(axis=1) > 0).any()
    return result, bag, params, driver_log, emulator_log


def _safe_torque_at_the_end(result, params, measured=None):
    """Every joint's torque over the run's last rows is the damping safe torque -D qd (a
    faulted drive's own reaction, its dynamic brake, is the same law), to the drives' per
    mille quanta. measured: the joints whose drives still answer (default: all)."""
    p = load_config(params)['plant_simulator']
    measured = list(range(len(p['joints']))) if measured is None else measured
    result.tau_applied, result.qd = result.tau_applied[:, measured], result.qd[:, measured]
    damping = np.array(p['safe_damping'])[measured]
    finite = (np.isfinite(result.tau_applied).all(axis=1)
              & np.isfinite(result.qd).all(axis=1))
    n = np.flatnonzero(finite)[-1] + 1     # the last row holding a state and its torque
    tail = result.tau_applied[n - 200:n]
    # the torque acts on a velocity one to a few periods old (the bus's SYNC, the delay);
    # rows whose state or torque the recording lacks are left out
    misfit = np.min([np.abs(tail + damping * result.qd[n - 200 - lag:n - lag])
                     for lag in range(4)], axis=0)
    kept = finite[n - 200:n] & np.isfinite(misfit).all(axis=1)
    assert kept.sum() > 150, kept.sum()
    assert np.all(misfit[kept] < 0.1 + 0.05 * np.abs(tail[kept])), misfit[kept].max(axis=0)


@pytest.mark.flaky(reruns=2, reruns_delay=2)      # real time on a shared host (test_graph.py)
def test_the_graph_through_the_bus_a_drive_fault_and_the_reset(tmp_path, ros_env, processes):
    result, bag, params, driver_log, _log = _graph_with(
        f'over_current:knee_flexion@{FAULT_AT_S}', tmp_path, ros_env, processes)
    # the fault, named in /diagnostics and the log: its EMCY code and register, its joint
    driver = last_diagnostics(bag)['plant_simulator']
    assert '0x2310 continuous over-current' in driver['drive_fault'], driver
    assert 'knee_flexion (node 4, bus leg_b)' in driver['drive_fault'], driver
    assert 'EMCY 0x2310' in driver_log.read_text()
    _safe_torque_at_the_end(result, params)
    # the operator's reset: a fault reset, and the drives back in operation enabled
    done = subprocess.run([sys.executable, '-m', 'exo_rmrctc.cli', 'estop', 'reset',
                           '--wait', '20'], env=ros_env, capture_output=True, text=True,
                          timeout=120)
    assert 'plant_simulator: ' in done.stdout and 'fault reset sent' in done.stdout, done.stdout
    assert _wait_for(driver_log, 'drives back in operation enabled', 30), driver_log.read_text()


@pytest.mark.flaky(reruns=2, reruns_delay=2)      # real time on a shared host (test_graph.py)
def test_a_drive_that_goes_silent_is_named_and_every_joint_gets_the_safe_torque(
        tmp_path, ros_env, processes):
    # the drive sends and hears nothing from 3 s on: no heartbeat, no TPDO, no EMCY
    result, bag, params, driver_log, emulator_log = _graph_with(
        f'silent:hip_rotation@{FAULT_AT_S}', tmp_path, ros_env, processes)
    driver = last_diagnostics(bag)['plant_simulator']
    assert 'hip_rotation (node 3, bus leg_a) lost: no heartbeat' in driver['drive_fault'], \
        driver
    assert 'lost: no heartbeat' in driver_log.read_text()
    # the silent drive's own watchdog, which no longer hears the master, brakes its joint;
    # the driver has no measurement of it any longer, and the safe torque on the others
    assert "hip_rotation (node 3): the master's heartbeat lost" in emulator_log.read_text()
    joints = load_config(params)['plant_simulator']['joints']
    _safe_torque_at_the_end(result, params,
                            [j for j, name in enumerate(joints) if name != 'hip_rotation'])
