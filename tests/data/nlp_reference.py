"""The planner's NLP as numbers, for an equality test of the formulation before and after a change.

``python tests/data/nlp_reference.py`` writes ``nlp_reference.npz`` beside this file (and, with
``--solve``, prints IPOPT's iterations and cost on along_rail). For each built-in scenario in
:data:`SCENARIOS`, the first ranked candidate's NLP: sizes, variable, constraint and parameter
names and bounds, the initial guess, and at x0 and at one fixed random point the objective, the
constraints, the constraint Jacobian (its sparsity once, its values at each point) and the Hessian of the Lagrangian (at
fixed random multipliers). Arrays are stored whole (float64, compressed).

The file was written at commit 2f25e5c, before the formulation was split into families
(baselines/planner/families.py), and the split reproduces it bit for bit; rewrite it only for a
change that means to change the NLP. The IPOPT solve of along_rail took 42 iterations to a cost of
53.774604372377212 before and after.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

SCENARIOS = ("along_rail", "multi_rail")
REFERENCE = Path(__file__).with_name("nlp_reference.npz")


def build(name: str):
    """The Formulation of the first ranked candidate of a built-in scenario (default parameters)."""
    from eva_gym.robot import robot_info
    from eva_gym.scenario import load_scenario
    from baselines.planner import constraints as C
    from baselines.planner.formulation import Formulation
    from baselines.planner.parameters import PlannerParameters
    from baselines.planner.solve import candidates

    sc, rb, prm = load_scenario(name), robot_info(), PlannerParameters()
    cands, why = candidates(sc, rb, prm)
    assert cands, why
    return Formulation(sc, rb, prm, cands[0], {g.gid: g for g in C.graspables(sc)})


def snapshot(form, hessian: bool = True) -> dict:
    """The NLP of ``form`` as named numpy arrays (see the module docstring)."""
    import casadi as ca

    nlp = form.nlp
    x, g, p = ca.vertcat(*nlp.x), ca.vertcat(*nlp.g), ca.vertcat(*nlp.p)
    lbx, ubx, lbg, ubg = form.bounds()
    x0 = np.concatenate(nlp.x0)
    pv = np.concatenate(nlp.p_val) if nlp.p_val else np.zeros(0)
    rng = np.random.default_rng(20)
    xr = x0 + rng.normal(scale=0.05, size=x0.shape)
    lam = rng.normal(size=g.shape[0])
    J = ca.jacobian(g, x)
    outs, names = [form.J, g, J], ["f", "g", "jac"]
    lam_s = ca.MX.sym("lam", g.shape[0])
    if hessian:
        H = ca.hessian(form.J + ca.dot(lam_s, g), x)[0]
        outs.append(ca.triu(H))
        names.append("hess")
    fun = ca.Function("nlp", [x, p, lam_s], outs).expand()
    out = {
        "n_x": np.array(x.shape[0]), "n_g": np.array(g.shape[0]), "n_p": np.array(p.shape[0]),
        "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg, "x0": x0, "p": pv, "x_random": xr,
        "gname": np.array(nlp.gname), "xname": np.array(list(nlp.slices)),
        "xslices": np.array([[s.start, s.stop] for s in nlp.slices.values()]),
        "pname": np.array(list(nlp.pslices)),
        "substeps": np.array(form.substeps),
    }
    for tag, xv in (("x0", x0), ("xr", xr)):
        vals = fun(xv, pv, lam)
        for nm, v in zip(names, vals):
            if nm == "f":
                out[f"{nm}_{tag}"] = np.array(float(v))
            elif nm in ("jac", "hess"):
                rowptr, cols = v.sparsity().get_crs()  # the function's structure: the same at any point
                out[f"{nm}_rowptr"] = np.asarray(rowptr, np.int64)
                out[f"{nm}_cols"] = np.asarray(cols, np.int64)
                out[f"{nm}_{tag}"] = _crs_values(v)
            else:
                out[f"{nm}_{tag}"] = np.asarray(v).ravel()
    return out


def _crs_values(v) -> np.ndarray:
    """Nonzeros of a DM in CRS (row-major) order."""
    return np.asarray(v.T.nonzeros(), float)  # CCS of the transpose is CRS of v


def write(path: Path = REFERENCE) -> None:
    arrays = {}
    for name in SCENARIOS:
        for k, v in snapshot(build(name)).items():
            arrays[f"{name}/{k}"] = v
    np.savez_compressed(path, **arrays)


def solve_along_rail() -> tuple[int, float, str]:
    sol = build("along_rail").solve()
    return sol.iterations, sol.cost, sol.status


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    if "--solve" in sys.argv:
        print("along_rail solve: iterations %d cost %.17g status %s" % solve_along_rail())
    else:
        write()
        print("wrote", REFERENCE, REFERENCE.stat().st_size, "bytes")
