"""The parameter tables: every node's parameters and the offline tools', one row each (name,
kind, default, description, constraint). core/params.py is where they are read from: ROS
nodes declare their parameters from these rows, and load_config validates a parameter file
against the same ones.
"""
from exo_rmrctc.core.control.laws import CONTROLLER_NAMES
from exo_rmrctc.core.control.laws import DESIGNED_OWN
from exo_rmrctc.core.control.laws import LAWS
from exo_rmrctc.core.model.kinematics import DEFAULT_EFFORT_LIMIT
from exo_rmrctc.core.model.kinematics import JOINT_NAMES
from exo_rmrctc.core.param_spec import f7 as _f7
from exo_rmrctc.core.param_spec import Param
from exo_rmrctc.core.plants.engines import ENGINE_NAMES
from exo_rmrctc.core.trajectory import PROTOCOL_AMPLITUDE_DEG
from exo_rmrctc.core.trajectory import PROTOCOL_PERIOD_S

__all__ = ['SHARED', 'NODES', 'TABLES', 'PER_RUN', 'SCHEDULE', 'DESIGNED', 'SAFE_DAMPING',
           'CONTINUOUS_TORQUE']


# The shipped gains: `exo-rmrctc gains --design` for the default rates on the protocol's
# workspace (docs/gains.md); test/core/tuning/ checks that the design reproduces them.
DESIGNED = {
    'joint_controller': {
        'kp': [2324.0, 5876.0, 43.74, 983.6, 216.0, 779.0, 97.05],
        'ki': [14180.0, 35590.0, 109.2, 4869.0, 4032.0, 28680.0, 2039.0],
        'kv': [102.8, 171.9, 5.841, 35.2, 3.859, 7.052, 1.54]},
    'model_node': {'kp': [2025.0] * 7, 'kv': [90.0] * 7},
    # each controller's own (core/control/laws.py): 'weighted', 'observer', 'ctc'
    **DESIGNED_OWN,
}
# The safe torque's damping, N m s/rad: enough to stop a swinging limb in well under a second,
# low enough on the light distal joints (knee rotation, ankle) to stay stable with several
# periods of delay along the leg's lightest inertia direction (docs/safety.md).
SAFE_DAMPING = [10.0, 10.0, 2.0, 5.0, 0.3, 0.5, 0.2]
# The motors' continuous torque, N m: a third of the peak (the effort limit), as for the
# geared motors of lower-limb exoskeletons; the protocols' RMS torques stay under half of it
# at every joint, with every controller (bench/bench_thermal.py).
CONTINUOUS_TORQUE = [round(t / 3.0, 1) for t in DEFAULT_EFFORT_LIMIT]


# Parameters every node of the graph shares (YAML section "/**").
SHARED = (
    Param('base_period_s', 'float', 0.001, 'base period of the fast loops; every rate is an '
          'integer ratio of it', lo=1e-4, hi=0.1, read_only=True, unit='s'),
    Param('model_rate_ratio', 'int', 10, 'reference model period / base period (100 Hz at '
          '1 ms)', lo=1, hi=1000, read_only=True),
    Param('lockstep', 'bool', False, 'simulation time: the plant publishes /clock and waits '
          "for each step's command; every node uses sim time", read_only=True),
    Param('clock_ratio', 'int', 10, 'lockstep: the plant publishes /clock every this many '
          'steps, and the trajectory publisher the model ticks of each such period at its '
          'start (the nodes compute from message stamps; every node handles every /clock)',
          lo=1, hi=1000, read_only=True),
    Param('duration_s', 'float', 0.0, "the run's length: in lockstep, the sim time after "
          'which the plant stops advancing; in real time, the wall time `exo-rmrctc run` runs '
          'for (0: until stopped)', lo=0, hi=1e6, read_only=True, unit='s'),
    Param('realtime_priority', 'int', 80, 'SCHED_FIFO priority of the 1 kHz threads of '
          'plant_simulator and joint_controller (0: normal scheduling); falls back to normal, '
          'with a warning, where the host does not allow it', lo=0, hi=99, read_only=True),
    Param('joints', 'str[]', list(JOINT_NAMES), 'joint names, in the order of every array',
          length=7, read_only=True),
    Param('controller', 'str', 'rmrctc', 'the control law the model node and the joint '
          'controller run (core/control/laws.py; `exo-rmrctc controllers` lists them)',
          choices=CONTROLLER_NAMES, read_only=True),
    Param('scenario', 'str', 'sequential', 'reference trajectory',
          choices=('sequential', 'simultaneous', 'csv'), read_only=True),
    Param('csv_path', 'str', '', "trajectory file when scenario is 'csv'", read_only=True),
    Param('amplitude_deg', 'float[]', list(PROTOCOL_AMPLITUDE_DEG), 'raised-cosine amplitudes '
          'in the anatomical direction of each joint', lo=-180, hi=180, length=7,
          read_only=True, unit='deg'),
    Param('period_s', 'float', PROTOCOL_PERIOD_S, 'raised-cosine period', lo=0.1, hi=600,
          read_only=True, unit='s'),
    Param('cycles', 'int', 2, "cycles of the 'simultaneous' scenario", lo=1, hi=1000,
          read_only=True),
    Param('model_subject', 'str', 'paper', "controller's model: Table 5 or from weight/height",
          choices=('paper', 'weight_height'), read_only=True),
    Param('model_weight_lb', 'float', 163.0, 'model subject weight', lo=40, hi=500,
          read_only=True, unit='lb'),
    Param('model_height_in', 'float', 67.0, 'model subject height', lo=36, hi=96,
          read_only=True, unit='in'),
    Param('model_payload_kg', 'float', 0.0, "mass at the foot CoM that the controller's "
          'model includes: what is strapped to the foot and known (a foot plate, a shoe, an '
          'ankle weight), entered as it is weighed', lo=0, hi=50, read_only=True, unit='kg'),
    Param('friction_omega_brk', 'float', 0.1, 'breakaway velocity of Eq 41', lo=1e-4, hi=10,
          read_only=True, unit='rad/s'),
    Param('friction_viscous', 'float', 0.1, 'viscous coefficient f of Eq 41', lo=0, hi=100,
          read_only=True, unit='N m s/rad'),
    Param('friction_coulomb_ratio', 'float', 0.1, 'T_C / T_peak (Table 5)', lo=0, hi=1,
          read_only=True),
    Param('friction_breakaway_ratio', 'float', 0.15, 'T_brk / T_peak (Table 5)', lo=0, hi=1,
          read_only=True),
    Param('friction_peak_torque_nm', 'float[]', [], 'T_peak per joint; empty: the peak '
          '|torque| the model needs on the scenario (Table 5 rule)', lo=0, hi=1e4, length=7,
          allow_empty=True, read_only=True, unit='N m'),
    Param('velocity_filter_hz', 'float[]', [0.0] * 7, "the joint states' velocities: "
          'estimated from the read positions, a backward difference through a first-order '
          "low-pass of this cutoff per joint (0 on every joint: the plant's exact velocity). "
          "The plant simulator (or a driver) applies it; the joint controller's observer is "
          'matched to it', lo=0, hi=1e5, length=7, read_only=True, unit='Hz'),
)

NODES = {
    'trajectory_publisher': (),
    'model_node': (
        _f7('kp', DESIGNED['model_node']['kp'], 'loop 1 (model CTC) proportional gain', lo=0,
            unit='1/s^2'),
        _f7('kv', DESIGNED['model_node']['kv'], 'loop 1 (model CTC) derivative gain', lo=0,
            unit='1/s'),
        Param('include_coriolis', 'bool', False, 'add V to the model (MRCTC); RMRCTC omits it',
              read_only=True),
        Param('reference_timeout_s', 'float', 0.1, 'real time: with no valid reference for '
              'this long the model holds its last position at rest', lo=1e-3, hi=10,
              read_only=True, unit='s'),
        Param('rejoin_s', 'float', 1.0, 'after a restart from the measured pose, the model '
              'rejoins the reference along a minimum-jerk blend over this time', lo=1e-3,
              hi=60, read_only=True, unit='s'),
    ),
    'joint_controller': (
        _f7('kp', DESIGNED['joint_controller']['kp'], 'loop 2 PID proportional gain', lo=0,
            unit='N m/rad'),
        _f7('ki', DESIGNED['joint_controller']['ki'], 'loop 2 PID integral gain', lo=0,
            unit='N m/(rad s)'),
        _f7('kv', DESIGNED['joint_controller']['kv'], 'loop 2 PID derivative gain', lo=0,
            unit='N m s/rad'),
        Param('effort_limit', 'float[]', list(DEFAULT_EFFORT_LIMIT), 'command saturation '
              '(anti-windup)', lo=0, length=7, read_only=True, unit='N m'),
        Param('friction_feedforward', 'bool', True, 'add tau_f = F(model velocity) (Eq 54; '
              'MRCTC and CTC have none)', read_only=True),
        # the parameters only one controller reads, declared in its row
        *(param for law in LAWS.values() for param in law.params),
        Param('max_state_age_s', 'float', 0.02, 'real time: a joint state older than this '
              '(its stamp against this node clock) is dropped as stale', lo=1e-4, hi=1,
              read_only=True, unit='s'),
        Param('state_timeout_s', 'float', 0.05, 'real time: a gap this long between valid '
              'joint states means safe mode, then a ramped resume', lo=1e-3, hi=1,
              read_only=True, unit='s'),
        Param('model_timeout_s', 'float', 0.05, 'a model tick older than this at the state '
              'stamp means safe mode (the model node has stopped)', lo=1e-3, hi=10,
              read_only=True, unit='s'),
        Param('safe_damping', 'float[]', list(SAFE_DAMPING), 'safe torque -D qd in safe mode '
              'and under e-stop (docs/safety.md)', lo=0, length=7, read_only=True,
              unit='N m s/rad'),
        Param('resume_ramp_s', 'float', 0.2, 'leaving safe mode: the torque blends from the '
              'safe torque to control over this time, integral reset', lo=0, hi=10,
              read_only=True, unit='s'),
        Param('model_restart_after_s', 'float', 0.5, 'leaving a safe period at least this '
              'long, the reference model first restarts from the measured pose '
              '(/exo/model_restart); 0: never', lo=0, hi=600, read_only=True, unit='s'),
        Param('max_following_error_deg', 'float', 10.0, 'a joint this far from the reference '
              'model means a following-error fault: the safe torque for at least '
              'model_restart_after_s (0.5 s if that is 0), then the resume of any long safe '
              'period (a loop whose delays outgrew its gains must not keep driving the '
              'leg); 0: no limit', lo=0, hi=360, read_only=True, unit='deg'),
        Param('liveness_ratio', 'int', 10, 'publish the count of commands sent on '
              '/liveness_controller/commands after every this many commands (10: 100 Hz at '
              '1 ms), for a driver behind a JointGroupEffortController, which holds the last '
              'command for ever (docs/hardware.md); keep it well under command_timeout_s',
              lo=1, hi=1000, read_only=True),
        Param('driver_liveness', 'bool', False, 'real time: watch the count of measurements '
              'the driver publishes on /driver_liveness_broadcaster/joint_states (a '
              'joint_state_broadcaster stamps every state with its own update time and '
              'republishes a frozen one): a count that has not changed for state_timeout_s '
              'means safe mode, as a stale state does (docs/hardware.md)', read_only=True),
    ),
    'plant_simulator': (
        Param('engine', 'str', 'builtin', "the physics: 'builtin' (core/plants/builtin.py) or "
              "'mujoco' "
              '(core/plants/mujoco_engine.py, MuJoCo built from the URDF)', choices=ENGINE_NAMES,
              read_only=True),
        Param('plant_subject', 'str', 'model', "'model': the controller's subject; or Table 5 "
              'or weight/height', choices=('model', 'paper', 'weight_height'), read_only=True),
        Param('plant_weight_lb', 'float', 163.0, 'plant subject weight', lo=40, hi=500,
              read_only=True, unit='lb'),
        Param('plant_height_in', 'float', 67.0, 'plant subject height', lo=36, hi=96,
              read_only=True, unit='in'),
        Param('payload_kg', 'float', 0.0, 'point mass at the foot CoM', lo=0, hi=50,
              read_only=True, unit='kg'),
        Param('friction_scale', 'float', 1.0, "plant friction torques / the model's", lo=0,
              hi=100, read_only=True),
        Param('omega_brk_scale', 'float', 1.0, "plant friction's breakaway velocity / the "
              "model's (friction_omega_brk)", lo=1e-3, hi=1e3, read_only=True),
        Param('encoder_bits', 'int', 0, 'absolute encoder resolution: positions are read to '
              '2 pi / 2^bits (0: exactly)', lo=0, hi=64, read_only=True),
        Param('effort_limit', 'float[]', list(DEFAULT_EFFORT_LIMIT), 'actuator saturation',
              lo=0, length=7, read_only=True, unit='N m'),
        Param('delay_periods', 'int', 0, 'the command answering the state of step k takes '
              'effect at step k + delay_periods (0: within the same period); in real time on '
              "top of the host's own delay", lo=0, hi=1000, read_only=True),
        Param('substeps_min', 'int', 1, 'fewest implicit substeps per base period (more are '
              'taken automatically when the friction needs them)', lo=1, hi=256,
              read_only=True),
        Param('friction_ratio', 'int', 10, '/exo/plant/friction_torque every this many base '
              'periods (simulator-only ground truth; fewer messages, less jitter)', lo=1,
              hi=1000, read_only=True),
        Param('start_paused', 'bool', True, 'hold still (publishing the state) until the '
              '~/start service is called, as brakes would', read_only=True),
        Param('command_timeout_s', 'float', 0.05, 'real time: with no valid command for this '
              'long the actuators apply the safe torque', lo=1e-3, hi=10, read_only=True,
              unit='s'),
        Param('safe_damping', 'float[]', list(SAFE_DAMPING), 'safe torque -D qd on command '
              'timeout and under e-stop (docs/safety.md)', lo=0, length=7, read_only=True,
              unit='N m s/rad'),
        Param('resume_ramp_s', 'float', 0.2, 'commands returning after a timeout or an e-stop '
              'reset blend in from the safe torque over this time', lo=0, hi=10,
              read_only=True, unit='s'),
        Param('end_stops', 'bool', True, 'model the joint end stops, 5 deg beyond each range '
              'of motion', read_only=True),
        Param('range_guard', 'bool', True, 'torque that pushes a joint further out fades to 0 '
              'over the outer half of the margin from its range of motion to its end stop '
              '(core/safety/actuator_guard.py)',
              read_only=True),
        Param('heartbeat_timeout_s', 'float', 0.0, 'real time: with no true /exo/heartbeat '
              'from the operator device for this long (or a false one), the safe torque until '
              'it beats again and ~/reset_estop is called; 0: not watched', lo=0, hi=60,
              read_only=True, unit='s'),
        Param('continuous_torque', 'float[]', list(CONTINUOUS_TORQUE), "the motors' continuous "
              'torque, for the I^2 t guard (effort_limit is their peak)', lo=1e-3, length=7,
              read_only=True, unit='N m'),
        Param('thermal_time_constant_s', 'float', 60.0, "the motors' thermal time constant "
              '(the I^2 t guard, core/safety/thermal.py)', lo=1e-3, hi=1e5, read_only=True,
              unit='s'),
        Param('thermal_warn_at', 'float', 0.8, 'I^2 t load (1: the rating) at which the guard '
              'warns; at 1 it derates the joint to its continuous torque until the load is '
              'back under this', lo=0.01, hi=0.99, read_only=True),
        Param('behind_controller_manager', 'bool', False, 'the leg behind a '
              "controller_manager's topic-based hardware interface (docs/hardware.md): take "
              "commands from /exo/joint_commands only, watch the joint controller's "
              '/liveness_controller/commands (no change for command_timeout_s: the safe '
              'torque), publish the count of its measurements on '
              '/driver_liveness_broadcaster/joint_states and no /robot_description (the '
              "controller_manager's URDF is the user's)", read_only=True),
    ),
    'recorder': (
        Param('path', 'str', '', 'MCAP file to write (required)', read_only=True),
        Param('topics', 'str[]', [], 'topics to record; empty: every topic of the contract',
              read_only=True),
        Param('chunk_size_kib', 'int', 256, 'MCAP chunk size: bounds what a crash loses',
              lo=4, hi=65536, read_only=True, unit='KiB'),
        Param('compression', 'str', 'zstd', 'chunk compression',
              choices=('zstd', 'lz4', 'none'), read_only=True),
        Param('realtime_priority', 'int', 0, 'SCHED_FIFO priority of the recorder (0: normal '
              'scheduling)', lo=0, hi=99, read_only=True),
        Param('tf_rate_hz', 'float', 100.0, 'rate of the /tf written from /joint_states and '
              '/robot_description (0: no /tf, /tf_static)', lo=0, hi=10000, read_only=True,
              unit='Hz'),
        Param('batch_s', 'float', 0.02, 'take what arrived every this often instead of waking '
              'for every message (at most a second: the writers keep that much)', lo=0, hi=1,
              read_only=True, unit='s'),
        Param('run_meta', 'str', '', "what the run runs, as JSON (the launcher's "
              "core.run_setup.conditions_meta), written into the bag as an offline run's is, "
              'so that its report names the scenario, the controller and the conditions; '
              'empty: none', read_only=True),
    ),
    'live_view': (
        Param('host', 'str', '127.0.0.1', 'the address the Foxglove WebSocket server binds to '
              '(0.0.0.0: every interface; docs/viewing.md says what that opens)',
              read_only=True),
        Param('port', 'int', 8765, 'its port (0: any free one, named in /diagnostics)', lo=0,
              hi=65535, read_only=True),
        Param('rate_hz', 'float', 50.0, 'at most this many messages a second (of their '
              'receive time) on each topic (0: every message)', lo=0, hi=10000,
              read_only=True, unit='Hz'),
        Param('topics', 'str[]', [], 'topics to serve; empty: every topic of the contract',
              read_only=True),
        Param('realtime_priority', 'int', 0, 'SCHED_FIFO priority of its input thread (0: '
              'normal scheduling)', lo=0, hi=99, read_only=True),
        Param('tf_rate_hz', 'float', 1000.0, 'rate of the /tf served from the /joint_states '
              'that pass the throttle and /robot_description (0: no /tf, /tf_static)', lo=0,
              hi=10000, read_only=True, unit='Hz'),
        Param('batch_s', 'float', 0.02, 'take what arrived every this often (at most a '
              'second)', lo=0, hi=1, read_only=True, unit='s'),
    ),
    'player': (
        Param('path', 'str', '', 'MCAP file to play (required)', read_only=True),
        Param('topics', 'str[]', [], 'topics to play; empty: all', read_only=True),
        Param('rate', 'float', 1.0, 'playback speed factor', lo=0.01, hi=100, read_only=True),
        Param('loop', 'bool', False, 'start again at the end', read_only=True),
        Param('restamp', 'bool', True, 'shift stamps (JointState headers, data[0] of labelled '
              'arrays) to the time of playing, so consumers see fresh data', read_only=True),
        Param('start_delay_s', 'float', 5.0, 'wait at most this long for a subscriber on every '
              'topic before the first message', lo=0, hi=600, read_only=True, unit='s'),
    ),
    # Offline simulator only: what the graph gets from its host instead.
    'simulator': (
        Param('delay_from', 'str', '', 'a real-time bag whose measured command delays '
              "(the host's stalls as commands held over them) are replayed instead of the "
              "plant's delay_periods", read_only=True),
    ),
}

TABLES = dict(NODES, **{'/**': SHARED})
PER_RUN = ('recorder', 'player', 'live_view')
# the shared parameters a node needs for its schedule (core/loops/schedule.py): the recorder takes
# these, and not the rest of the shared ones (its realtime_priority is its own)
SCHEDULE = ('lockstep', 'base_period_s', 'model_rate_ratio', 'duration_s', 'controller',
            'clock_ratio')
