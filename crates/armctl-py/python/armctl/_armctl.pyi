"""Type stubs of the native module (armctl._armctl); import from armctl."""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Floats = Union[npt.ArrayLike, float]
_PathLike = Union[str, "os.PathLike[str]"]

class Scenario:
    """A loaded, validated scenario (``armctl check`` has accepted it)."""

    @staticmethod
    def from_file(path: _PathLike) -> Scenario:
        """Reads and validates a scenario file; ValueError with the CLI's message if it is bad."""
    @staticmethod
    def from_toml(text: str, label: str = "<string>") -> Scenario:
        """Parses and validates TOML text; ``label`` names it in messages (and a
        relative ``plant.urdf`` is relative to the label's directory)."""
    def to_toml(self) -> str:
        """The resolved scenario, every default spelled out (``scenario.toml``
        of ``armctl run`` without its two comment lines)."""
    def with_overrides(self, overrides: Dict[str, float]) -> Scenario:
        """A new scenario with values set by a sweep's dotted keys
        (``{"controller.kp": 10.0, "plant.q0[1]": 0.2}``; a key naming a list
        sets every element), validated like a file."""
    @property
    def source(self) -> str:
        """Where it came from: the path, or the label of ``from_toml``."""
    @property
    def n_joints(self) -> int:
        """The number of joints of the arm."""
    @property
    def duration(self) -> float:
        """Simulated time (s)."""
    @property
    def control_period(self) -> float:
        """Control period (s)."""

class Run:
    """The result of :func:`armctl.run`."""

    @property
    def trajectory(self) -> Dict[str, np.ndarray]:
        """Column name -> 1-D float64 array: the columns and values of ``trajectory.csv``."""
    @property
    def summary(self) -> Dict[str, Any]:
        """The dict of ``summary.json``."""
    @property
    def completed(self) -> bool:
        """Whether the whole duration was simulated (False: it diverged, and
        ``summary["reason"]`` says why)."""
    @property
    def columns(self) -> List[str]:
        """The column names, in the order of ``trajectory.csv``."""
    def to_pandas(self) -> Any:
        """The trajectory as a pandas DataFrame (needs pandas)."""
    def __len__(self) -> int:
        """The number of samples (rows of ``trajectory.csv``)."""

class Controller:
    """A scenario's controller, with the scenario's reference and actuator
    limit, to step in your own loop: the very torques the simulator applies
    for the same measurements."""

    @staticmethod
    def from_scenario(scenario: Union[Scenario, _PathLike]) -> Controller:
        """The controller of ``scenario``, as a run starts it."""
    def update(self, t: float, q: npt.ArrayLike, v: Optional[npt.ArrayLike] = None) -> np.ndarray:
        """One sample at time ``t`` (s) from the measured positions ``q`` (rad)
        and, exactly when the scenario's sensor measures velocity, ``v``
        (rad/s): the torque the actuator applies (N m; the command clamped to
        ``actuator.torque_limit``), tracking the scenario's reference at t."""
    def reset(self) -> None:
        """Back to the state right after construction."""
    def reference(self, t: float) -> Dict[str, np.ndarray]:
        """The scenario's reference at ``t``: ``q``, ``v``, ``a``, ``jerk``."""
    @property
    def n_joints(self) -> int:
        """The number of joints."""
    @property
    def period(self) -> float:
        """The control period (s)."""
    @property
    def name(self) -> str:
        """The controller's kind (``summary.json``'s ``controller``)."""
    @property
    def joint_names(self) -> List[str]:
        """The joint names, root to tip."""
    @property
    def tau(self) -> Optional[np.ndarray]:
        """The last update's applied torque (N m); None before the first."""
    @property
    def tau_commanded(self) -> Optional[np.ndarray]:
        """The last update's torque before the actuator's limit (N m)."""
    @property
    def velocity_estimate(self) -> Optional[np.ndarray]:
        """The velocity the last update used, if it estimates one (rad/s; ``v_est``)."""
    @property
    def friction_estimate(self) -> Optional[np.ndarray]:
        """The last update's friction estimate, if any (N m; ``friction_est``)."""
    @property
    def sigma(self) -> Optional[float]:
        """The prescribed performance bound at the last update (rad; ``sigma``), if any."""

class Arm:
    """An arm's rigid-body dynamics (friction left out)."""

    @staticmethod
    def from_urdf(path: _PathLike, tip_link: Optional[str] = None) -> Arm:
        """A serial chain read from a URDF file (``tip_link``: its last link where the arm branches)."""
    @staticmethod
    def from_scenario(scenario: Union[Scenario, _PathLike]) -> Arm:
        """The arm of a scenario (its ``[plant]`` section)."""
    @property
    def name(self) -> str:
        """The arm's name."""
    @property
    def n_joints(self) -> int:
        """The number of joints."""
    @property
    def joint_names(self) -> List[str]:
        """The joint names, root to tip."""
    def mass_matrix(self, q: npt.ArrayLike) -> np.ndarray:
        """M(q), n x n (kg m^2)."""
    def coriolis(self, q: npt.ArrayLike, v: npt.ArrayLike) -> np.ndarray:
        """C(q, v), n x n; ``C @ v`` is the Coriolis and centrifugal torque."""
    def gravity(self, q: npt.ArrayLike) -> np.ndarray:
        """G(q) (N m)."""
    def forward_dynamics(self, q: npt.ArrayLike, v: npt.ArrayLike, tau: npt.ArrayLike) -> np.ndarray:
        """M(q)^-1 (tau - C(q, v) v - G(q)) (rad/s^2)."""
    def inverse_dynamics(self, q: npt.ArrayLike, v: npt.ArrayLike, a: npt.ArrayLike) -> np.ndarray:
        """M(q) a + C(q, v) v + G(q) (N m)."""

class LuGre:
    """LuGre friction (paper Eq. 7-9); the defaults are Table 1's."""

    def __init__(
        self,
        fc: float = 1.0,
        fs: float = 1.5,
        mu0: float = 1e3,
        mu1: float = 316.22776601683796,
        mu2: float = 0.4,
        vs: float = 1e-3,
        kappa: float = 1.0,
    ) -> None: ...
    def steady_state(self, v: _Floats) -> Any:
        """The torque in steady sliding at velocity v (N m), elementwise."""
    def torque(self, v: _Floats, z: Optional[_Floats] = None) -> Any:
        """The torque at velocity v and bristle deflection z (default 0)."""
    def deflection_rate(self, v: _Floats, z: _Floats) -> Any:
        """dz/dt (rad/s), elementwise."""
    def steady_state_deflection(self, v: _Floats) -> Any:
        """The deflection in steady sliding at v (rad), elementwise."""
    def simulate(self, t: npt.ArrayLike, v: npt.ArrayLike, z0: float = 0.0) -> Tuple[np.ndarray, np.ndarray]:
        """(torque, z) at each sample of t, v[k] held over [t[k], t[k+1]) (exact)."""
    @property
    def parameters(self) -> Dict[str, float]:
        """fc, fs, mu0, mu1, mu2, vs, kappa."""

class CoulombViscous:
    """Coulomb + viscous friction, regularised at v = 0."""

    def __init__(self, fc: float = 1.0, viscous: float = 0.4, v_reg: float = 1e-3) -> None: ...
    def steady_state(self, v: _Floats) -> Any:
        """The torque at velocity v (N m), elementwise."""
    def torque(self, v: _Floats, z: Optional[_Floats] = None) -> Any:
        """The torque at velocity v (z is ignored)."""

class Stribeck:
    """Static Stribeck friction, regularised at v = 0."""

    def __init__(
        self, fc: float = 1.0, fs: float = 1.5, vs: float = 1e-3, viscous: float = 0.4, v_reg: float = 1e-4
    ) -> None: ...
    def steady_state(self, v: _Floats) -> Any:
        """The torque at velocity v (N m), elementwise."""
    def torque(self, v: _Floats, z: Optional[_Floats] = None) -> Any:
        """The torque at velocity v (z is ignored)."""

def run(scenario: Union[Scenario, _PathLike], progress: Optional[Callable[[float], Any]] = None) -> Run: ...
def sweep(
    path: _PathLike,
    threads: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
) -> Dict[str, Any]: ...
def compare(scenario: Union[Scenario, _PathLike], controllers: Optional[List[str]] = None) -> Dict[str, Dict[str, Any]]: ...
def metric_names(joints: int) -> List[str]:
    """The metric columns of runs.csv and comparison.csv for an arm of ``joints`` joints."""
def _time_simulation(scenario: Union[Scenario, _PathLike], repeat: int = 5) -> float:
    """For bench/python/bench.py: the best wall time (s) of what `armctl run`
    computes before writing files (assemble, run, summary), inside Rust."""
