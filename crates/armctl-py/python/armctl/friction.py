"""Joint friction laws, evaluated on numbers or NumPy arrays.

- :class:`LuGre` (paper Eq. 7-9; defaults: Table 1): ``steady_state(v)``,
  the Stribeck curve in steady sliding; ``torque(v, z)``;
  ``deflection_rate(v, z)``; ``steady_state_deflection(v)``; and
  ``simulate(t, v, z0=0)``, the torque and bristle deflection in response to
  a velocity signal (``v[k]`` held over ``[t[k], t[k+1])``, solved exactly).
- :class:`CoulombViscous`, :class:`Stribeck`: the static laws, regularised
  at v = 0 as the simulator uses them: ``steady_state(v)``, ``torque(v)``.

The parameters are validated as in a scenario's ``[friction]`` section; a
bad one raises ``ValueError``.
"""

from ._armctl import CoulombViscous, LuGre, Stribeck

__all__ = ["CoulombViscous", "LuGre", "Stribeck"]
