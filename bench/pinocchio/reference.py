"""Reference values of the rigid-body dynamics of the shipped arms, computed
with Pinocchio (`pip install pin`), for the core crate's tests
(crates/armctl/tests/it/chain.rs), so that CI does not need Pinocchio.

    python3 bench/pinocchio/reference.py      # from the repository root

For each arm, at 25 random states (seeded): q, v, tau, a, and Pinocchio's
mass matrix (crba, symmetrised), nonlinear effects C(q, v) v + G(q) (nle),
gravity G(q) (computeGeneralizedGravity), inverse dynamics (rnea) and
forward dynamics (aba). Joints off the chain to `tip_link` are locked at
zero with buildReducedModel (the Panda's fingers), as armctl does.
Gravity is Pinocchio's default, 9.81 m/s^2 along -z."""

import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

# (name, URDF, joints off the chain to armctl's tip_link, locked at zero)
ROBOTS = [
    ("two-link", "robots/two-link/two-link.urdf", []),
    ("panda", "robots/panda/panda.urdf", ["panda_finger_joint1", "panda_finger_joint2"]),
    ("ur5", "robots/ur5/ur5.urdf", []),
    # The Panda to its left finger: a prismatic joint at the chain's end.
    ("panda-finger", "robots/panda/panda.urdf", ["panda_finger_joint2"]),
    # The synthetic arm to `tool` (its side branch locked) and to `side2`
    # (the main chain past the branch locked).
    ("edge-tool", "crates/armctl/tests/data/edge.urdf", ["side_j"]),
    ("edge-side", "crates/armctl/tests/data/edge.urdf", ["j2", "j3", "j4"]),
]


def model_of(path, locked):
    model = pin.buildModelFromUrdf(path)
    if locked:
        ids = [model.getJointId(name) for name in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def main(states=25):
    out_dir = Path("crates/armctl/tests/data/pinocchio")
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, path, locked in ROBOTS:
        model = model_of(path, locked)
        data = model.createData()
        rng = np.random.default_rng(20261216)
        rows = []
        for _ in range(states):
            # One coordinate per joint (armctl's q); Pinocchio represents a
            # continuous joint by (cos, sin).
            angles, q = [], []
            for joint in model.joints[1:]:
                lo = max(model.lowerPositionLimit[joint.idx_q], -np.pi)
                hi = min(model.upperPositionLimit[joint.idx_q], np.pi)
                if joint.nq == 2:
                    lo, hi = -np.pi, np.pi
                x = rng.uniform(lo, hi)
                angles.append(x)
                q.extend([np.cos(x), np.sin(x)] if joint.nq == 2 else [x])
            q = np.array(q)
            v = rng.uniform(-2.0, 2.0, model.nv)
            tau = rng.uniform(-20.0, 20.0, model.nv)
            a = rng.uniform(-5.0, 5.0, model.nv)
            m = pin.crba(model, data, q)
            m = np.triu(m) + np.triu(m, 1).T
            rows.append(
                {
                    "q": angles,
                    "v": v.tolist(),
                    "tau": tau.tolist(),
                    "a": a.tolist(),
                    "mass_matrix": m.tolist(),
                    "nonlinear": pin.nonLinearEffects(model, data, q, v).tolist(),
                    "gravity": pin.computeGeneralizedGravity(model, data, q).tolist(),
                    "inverse_dynamics": pin.rnea(model, data, q, v, a).tolist(),
                    "forward_dynamics": pin.aba(model, data, q, v, tau).tolist(),
                }
            )
        doc = {
            "robot": name,
            "urdf": path,
            "locked": locked,
            "joint_names": [n for n in model.names[1:]],
            "gravity": model.gravity.linear.tolist(),
            "pinocchio": pin.__version__,
            "states": rows,
        }
        (out_dir / f"{name}.json").write_text(json.dumps(doc, indent=1) + "\n")
        print(f"{name}: {model.nv} joints {doc['joint_names']}")


if __name__ == "__main__":
    main(*(int(x) for x in sys.argv[1:]))
