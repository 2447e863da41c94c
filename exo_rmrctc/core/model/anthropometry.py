"""Segment parameters of the thigh, shank and foot (paper Eqs 1-21 and Table 5).

Units: SI inside (kg, m, kg m^2). Imperial inputs only at the edge: ``weight_lb``, ``height_in``.

Errata applied (docs/model.md lists them, with the reasons):

* Eq 1 gives the body density as a specific gravity (g/cm^3), not lb/ft^3.
* Eqs 2-4 are used in the form ``T_d = 1.035 + 0.814 (B_d - 1)``, ``S_d = 1.065 + (B_d - 1)``,
  ``F_d = 1.071 + (B_d - 1)``; as printed they give densities near 2 g/cm^3, which no tissue has.
* Eqs 5-11 then reduce to ``m_seg = fraction * W * rho_seg / B_d``: the lb/ft^3 unit cancels.
* Table 5 unit typos: thigh CoM 6.69 in is 17.0 cm (not 170 cm); the inch values are used.

Each segment's principal moments are stored by anatomical axis, ``(long, mediolateral, other)``,
where "other" is the anteroposterior axis for thigh and shank and the vertical axis for the foot.
Eqs 19-21 list them in the paper's link-frame order; ``_RADII`` below maps them.
"""
from dataclasses import dataclass
from dataclasses import replace
import math

__all__ = ['Segment', 'Subject', 'LB_TO_KG', 'IN_TO_M', 'body_and_segment_densities',
           'segment_inertia_from_radii']

LB_TO_KG = 0.45359237
IN_TO_M = 0.0254

# Eqs 6-8: segment volume as a fraction of body volume.
_VOLUME_FRACTION = {'thigh': 0.0922, 'shank': 0.0464, 'foot': 0.0124}
# Eqs 12-15: segment length as a fraction of height.
_LENGTH_FRACTION = {'thigh': 0.245, 'shank': 0.285, 'foot': 0.152, 'ankle_height': 0.043}
# Eqs 16-18: CoM distance from the proximal joint as a fraction of segment length.
_COM_FRACTION = {'thigh': 0.41, 'shank': 0.393, 'foot': 0.445}
# Eqs 19-21: radii of gyration / length, as (long, mediolateral, other).
# Thigh (Eq 19): 0.124 is the long axis, 0.267 twice.  Shank (Eq 20): 0.114 is the long axis
# (printed second); 0.281 is taken as mediolateral and 0.275 as anteroposterior.  Foot (Eq 21):
# 0.124 about the long (anteroposterior) axis, 0.245 mediolateral, 0.257 vertical (the largest:
# that axis sees both the foot's length and its width).
_RADII = {'thigh': (0.124, 0.267, 0.267), 'shank': (0.114, 0.281, 0.275),
          'foot': (0.124, 0.245, 0.257)}

# Physically sensible input range; outside it Eqs 1-21 are extrapolations of no meaning.
_WEIGHT_LB_RANGE = (40.0, 500.0)
_HEIGHT_IN_RANGE = (36.0, 96.0)


@dataclass(frozen=True)
class Segment:
    """One rigid segment of the leg.

    Attributes
    ----------
    mass : float, kg
    length : float, m (proximal joint to distal joint; heel to toe for the foot)
    com : float, m, distance of the centre of mass from the proximal joint along the long axis
    inertia : (3,) tuple, kg m^2, principal moments about the CoM, (long, mediolateral, other)
    """

    mass: float
    length: float
    com: float
    inertia: tuple

    def __post_init__(self):
        for name in ('mass', 'length', 'com'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'segment {name} must be finite and > 0 ({name}: {value})')
        inertia = tuple(float(v) for v in self.inertia)
        if len(inertia) != 3 or not all(math.isfinite(v) and v > 0.0 for v in inertia):
            raise ValueError(f'segment inertia must be 3 finite values > 0 (inertia: {inertia})')
        object.__setattr__(self, 'inertia', inertia)
        if self.com > self.length:
            raise ValueError(f'segment com must be <= length (com: {self.com}, '
                             f'length: {self.length})')


@dataclass(frozen=True)
class Subject:
    """Thigh, shank and foot of one leg plus the ankle-to-sole height (m)."""

    thigh: Segment
    shank: Segment
    foot: Segment
    ankle_height: float
    weight_kg: float
    height_m: float
    label: str = ''

    SEGMENTS = ('thigh', 'shank', 'foot')

    def __post_init__(self):
        for name in ('ankle_height', 'weight_kg', 'height_m'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'subject {name} must be finite and > 0 ({name}: {value})')

    @classmethod
    def from_weight_height(cls, weight_lb, height_in):
        """Segment parameters from body weight and height by Eqs 1-21 (corrected densities).

        Parameters
        ----------
        weight_lb : float, lb, in [40, 500]
        height_in : float, in, in [36, 96]
        """
        w = _checked('weight_lb', weight_lb, _WEIGHT_LB_RANGE)
        h = _checked('height_in', height_in, _HEIGHT_IN_RANGE)
        densities = body_and_segment_densities(w, h)
        body = densities['body']
        segments = {}
        for name in cls.SEGMENTS:
            mass_lb = _VOLUME_FRACTION[name] * w * densities[name] / body
            mass = mass_lb * LB_TO_KG
            length = _LENGTH_FRACTION[name] * h * IN_TO_M
            segments[name] = Segment(mass=mass, length=length,
                                     com=_COM_FRACTION[name] * length,
                                     inertia=_principal_inertia(name, mass, length))
        return cls(ankle_height=_LENGTH_FRACTION['ankle_height'] * h * IN_TO_M,
                   weight_kg=w * LB_TO_KG, height_m=h * IN_TO_M,
                   label=f'{w:g} lb, {h:g} in', **segments)

    @classmethod
    def paper(cls):
        """Table 5's subject (163 lb, 67 in) with its unit typos corrected.

        Masses, lengths and CoM distances are Table 5's inch/pound values; inertias are its
        kg m^2 values.  Table 5 gives no ankle height: Eq 15 with H = 67 in is used.
        """
        def seg(mass_lb, length_in, com_in, inertia):
            return Segment(mass=mass_lb * LB_TO_KG, length=length_in * IN_TO_M,
                           com=com_in * IN_TO_M, inertia=inertia)
        # Table 5 prints inertia in link-frame order; reordered here to (long, ml, other).
        return cls(thigh=seg(12.45, 16.14, 6.69, (0.0151, 0.070, 0.070)),
                   shank=seg(7.67, 18.89, 7.48, (0.0107, 0.0648, 0.0620)),
                   foot=seg(2.05, 10.23, 4.5, (0.001, 0.0037, 0.0041)),
                   ankle_height=_LENGTH_FRACTION['ankle_height'] * 67.0 * IN_TO_M,
                   weight_kg=163.0 * LB_TO_KG, height_m=67.0 * IN_TO_M,
                   label='paper Table 5 (163 lb, 67 in)')

    def with_payload(self, payload_kg):
        """The same subject with a point mass (kg) added at the foot's centre of mass."""
        payload = float(payload_kg)
        if not (math.isfinite(payload) and payload >= 0.0):
            raise ValueError(f'payload_kg must be finite and >= 0 (payload_kg: {payload_kg})')
        if payload == 0.0:
            return self
        foot = replace(self.foot, mass=self.foot.mass + payload)
        return replace(self, foot=foot, label=f'{self.label} + {payload:g} kg at the foot')

    def segment_table(self):
        """Rows of (name, mass kg, length m, com m, I_long, I_ml, I_other kg m^2)."""
        return [(name, s.mass, s.length, s.com) + s.inertia
                for name, s in ((n, getattr(self, n)) for n in self.SEGMENTS)]


def body_and_segment_densities(weight_lb, height_in):
    """Specific gravities (g/cm^3) of the body (Eq 1) and segments (Eqs 2-4, corrected)."""
    c = height_in * weight_lb ** (-1.0 / 3.0)
    body = 0.6905 + 0.0297 * c
    excess = body - 1.0
    return {'body': body, 'thigh': 1.035 + 0.814 * excess, 'shank': 1.065 + excess,
            'foot': 1.071 + excess}


def segment_inertia_from_radii(segment_name, mass, length):
    """Eqs 19-21: principal moments (long, ml, other), kg m^2, for given mass and length."""
    return _principal_inertia(segment_name, mass, length)


def _principal_inertia(name, mass, length):
    return tuple(mass * (r * length) ** 2 for r in _RADII[name])


def _checked(name, value, bounds):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number ({name}: {value!r})') from None
    lo, hi = bounds
    if not (math.isfinite(v) and lo <= v <= hi):
        raise ValueError(f'{name} must be finite and in [{lo:g}, {hi:g}] ({name}: {value!r})')
    return v

