"""CANopen and CiA 402 without ROS: the units (units.py), the drive state machine
(cia402.py), PDO mappings (pdo.py), the bus load (busload.py), EMCY codes (emcy.py), the
driver's configuration and its checks (config.py), the cyclic master (master.py) and the
emulated drive (emulated.py). docs/canopen.md says how they fit."""
__all__ = ['busload', 'cia402', 'config', 'emcy', 'emulated', 'master', 'pdo', 'units']
