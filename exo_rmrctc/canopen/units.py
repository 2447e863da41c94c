"""The one place where a joint's SI quantities meet a CiA 402 drive's integers.

A drive sits on the motor side of a gearbox of `gear_ratio` (motor turns per joint turn) and
counts `increments_per_rev` per motor turn. CiA 402 (IEC 61800-7-201) gives:
- target torque 0x6071 and torque actual value 0x6077: INTEGER16, per mille of the motor
  rated torque 0x6076 (UNSIGNED32, mN m);
- position actual value 0x6064: INTEGER32, increments;
- velocity actual value 0x606C: INTEGER32, in the drive's velocity unit (here increments/s;
  'rpm' for drives that report motor rpm by default, such as Maxon's EPOS4).
`direction` (+1 or -1) says whether a positive motor turn is a positive joint angle, and
`zero_offset` is the position actual value (increments) read at the joint's zero.

The gearbox's losses are not modelled: the joint torque is the motor torque times the ratio.
"""
from dataclasses import dataclass
import math

__all__ = ['JointUnits', 'INT16_MAX', 'INT32_MAX', 'VELOCITY_UNITS']

INT16_MAX = 32767
INT32_MAX = 2 ** 31 - 1
VELOCITY_UNITS = ('increments_per_s', 'rpm')


@dataclass(frozen=True)
class JointUnits:
    """One joint's conversions.

    gear_ratio : motor turns per joint turn (> 0); increments_per_rev : encoder increments
    per motor turn; rated_torque_mnm : the motor's rated torque (0x6076), mN m;
    torque_constant : N m/A of the motor (for its current); direction : +1 or -1;
    zero_offset : increments at the joint's zero; velocity_unit : one of VELOCITY_UNITS.
    """

    gear_ratio: float
    increments_per_rev: int
    rated_torque_mnm: int
    torque_constant: float
    direction: int = 1
    zero_offset: int = 0
    velocity_unit: str = 'increments_per_s'

    def __post_init__(self):
        for name in ('gear_ratio', 'torque_constant'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be finite and > 0 ({name}: {value!r})')
        for name in ('increments_per_rev', 'rated_torque_mnm'):
            value = getattr(self, name)
            if int(value) != value or value <= 0:
                raise ValueError(f'{name} must be a positive integer ({name}: {value!r})')
        if self.direction not in (1, -1):
            raise ValueError(f'direction must be 1 or -1 (direction: {self.direction!r})')
        if int(self.zero_offset) != self.zero_offset or abs(self.zero_offset) > INT32_MAX:
            raise ValueError(f'zero_offset must be an INTEGER32 (zero_offset: '
                             f'{self.zero_offset!r})')
        if self.velocity_unit not in VELOCITY_UNITS:
            raise ValueError(f'velocity_unit must be one of {list(VELOCITY_UNITS)} '
                             f'(velocity_unit: {self.velocity_unit!r})')

    @property
    def joint_torque_per_mille(self):
        """N m at the joint of one per mille of the rated torque: the command's quantum."""
        return 1e-6 * self.rated_torque_mnm * self.gear_ratio

    @property
    def rad_per_increment(self):
        """rad at the joint of one encoder increment."""
        return 2.0 * math.pi / (self.increments_per_rev * self.gear_ratio)

    @property
    def peak_torque(self):
        """N m at the joint that the largest INTEGER16 target torque asks for."""
        return INT16_MAX * self.joint_torque_per_mille

    def torque_to_per_mille(self, tau):
        """Joint torque (N m) -> target torque 0x6071 (per mille of rated, rounded to the
        nearest and clipped to INTEGER16)."""
        value = round(self.direction * tau / self.joint_torque_per_mille)
        return int(min(max(value, -INT16_MAX), INT16_MAX))

    def per_mille_to_torque(self, value):
        """Torque value 0x6071 / 0x6077 (per mille of rated) -> joint torque, N m."""
        return self.direction * value * self.joint_torque_per_mille

    def position_to_increments(self, q):
        """Joint angle (rad) -> position value 0x6064 (increments, nearest)."""
        return int(round(self.direction * q / self.rad_per_increment)) + int(self.zero_offset)

    def increments_to_position(self, increments):
        """Position actual value 0x6064 (increments) -> joint angle, rad."""
        return self.direction * (increments - self.zero_offset) * self.rad_per_increment

    def _velocity_scale(self):
        """rad/s at the joint of one unit of 0x606C."""
        if self.velocity_unit == 'rpm':
            return 2.0 * math.pi / 60.0 / self.gear_ratio
        return self.rad_per_increment

    def velocity_to_value(self, qd):
        """Joint velocity (rad/s) -> velocity value 0x606C (nearest, INTEGER32)."""
        value = round(self.direction * qd / self._velocity_scale())
        return int(min(max(value, -INT32_MAX), INT32_MAX))

    def value_to_velocity(self, value):
        """Velocity actual value 0x606C -> joint velocity, rad/s."""
        return self.direction * value * self._velocity_scale()

    def motor_current(self, tau):
        """The motor's current (A) for a joint torque (N m)."""
        return abs(tau) / self.gear_ratio / self.torque_constant

