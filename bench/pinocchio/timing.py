"""Times Pinocchio's crba, rnea and aba on the Panda (to its hand, fingers
locked) at the state of crates/armctl/benches/chain.rs, from Python: best of
7 repeats of 20000 calls each. The figures include the Python binding's
call overhead, which is most of a call at this size.

    python3 bench/pinocchio/timing.py        # from the repository root, with `pip install pin`
"""

import timeit

import numpy as np
import pinocchio as pin

model = pin.buildModelFromUrdf("robots/panda/panda.urdf")
model = pin.buildReducedModel(
    model, [model.getJointId("panda_finger_joint1"), model.getJointId("panda_finger_joint2")], pin.neutral(model)
)
data = model.createData()
q = np.array([0.1, -0.5, 0.2, -2.0, 0.3, 1.5, 0.7])
v = np.array([0.5, -0.4, 0.3, 0.2, -0.1, 0.6, -0.7])
tau = np.array([1.0, -2.0, 0.5, 3.0, -0.2, 0.1, 0.05])
n = 20000
for name, f in [
    ("crba", lambda: pin.crba(model, data, q)),
    ("rnea", lambda: pin.rnea(model, data, q, v, tau)),
    ("aba", lambda: pin.aba(model, data, q, v, tau)),
    ("empty call (binding overhead floor)", lambda: pin.neutral(model)),
]:
    best = min(timeit.repeat(f, number=n, repeat=7)) / n
    print(f"{name}: {best * 1e9:.0f} ns per call")
