"""Add a term to the energy balance the FiPy way: side walls that dissipate fluctuation energy.
============================================================================================

The planar shear cell of the paper, but between two side walls a width W
apart, as in an annular shear cell of finite width or a channel. In the fast
flow, where the grains collide, each side wall dissipates fluctuation energy
like the bumpy walls of Eq. (12), at the rate c_w p T^1/2 / L_w per unit of
wall area (c_w the factor of (12), L_w the correlation length at the wall,
taken as one grain diameter here); spread over the width, both walls remove

    Gamma_side = 2 c_w p T^1/2 / (L_w W)      per unit volume of fast flow.

The term is written as FiPy terms in the unknown phi = ln T of the energy
balance: Gamma_side = K f p e^(phi/2) (f the fast fraction of the cell),
linearised about the current phi, is an explicit source and an
``ImplicitSourceTerm``. Its coefficient is a FiPy expression of phi, which
FiPy re-evaluates at every sweep by itself; the fast fraction comes from the
switch at nu_E, which the term's ``refresh`` copies at every sweep.

Which engine carries it: a term written in FiPy form only is carried by the
FiPy engine (``engine="fipy"``); the NumPy engine refuses it with a
ValueError that says so. Writing the term's ``numpy(a)`` method as well (it
adds -Gamma_side to ``a.src_E``) would let the NumPy engine carry it too.

Run::

    python examples/add_a_term.py

The state without side walls comes from the NumPy engine and starts each
FiPy run. The script prints delta and S without side walls and for each
width, and saves them against 1/W to ``examples/output/add_a_term.png``. GRANFLOW_QUICK=1 keeps one
width on a coarser mesh; GRANFLOW_OUTPUT sets the output directory.
"""

import os
from pathlib import Path

from fipy import CellVariable, ImplicitSourceTerm
from fipy.tools import numerix

import granflow
from granflow.physics.boundary import wall_dissipation_coefficient
from granflow.solvers.transient import Term

# --- parameters -----------------------------------------------------------------
H, V, G = 30.0, 2.0, 0.05           # the planar scene (gap, wall velocity, gravity)
WIDTHS = [40.0, 20.0, 10.0]         # distance between the side walls, in grain diameters
L_WALL = 1.0                        # correlation length at a side wall
MESH = dict()                       # the transient solver's default mesh
if os.environ.get("GRANFLOW_QUICK") == "1":
    WIDTHS, MESH = WIDTHS[-1:], dict(dx_fine=0.2)
OUTPUT = Path(os.environ.get("GRANFLOW_OUTPUT", Path(__file__).resolve().parent / "output"))
FIGURE = OUTPUT / "add_a_term.png"


class SideWallDissipation(Term):
    """Energy dissipated in the fast flow by two side walls W apart: 2 c_w p T^1/2 / (L_w W)."""

    balance = "energy"
    name = "side-wall dissipation"

    def __init__(self, width, material):
        self.K = 2.0 * wall_dissipation_coefficient(material) / (L_WALL * width)

    def fipy(self, f):
        # f.phi is ln T, f.p_var the pressure, f.w_E the weight of the energy balance's cells
        self.fast = CellVariable(mesh=f.mesh, value=0.0)
        sink = self.K * f.w_E * self.fast * f.p_var * numerix.exp(f.phi / 2.0)
        # K e^(phi/2) ~ sink (1 + (phi_new - phi)/2): explicit part and implicit part
        return -sink * (1.0 - f.phi / 2.0), ImplicitSourceTerm(coeff=-sink / 2.0, var=f.phi)

    def refresh(self, f):
        self.fast.setValue(f.switch.fast_frac)        # the fast fraction of each cell


# --- compute ------------------------------------------------------------------------
scene = granflow.Planar(h=H, V=V, g=G)
# the paper's terms alone: the NumPy engine (fast); its state starts the FiPy runs
plain = granflow.solve(scene, method="transient", **MESH)
try:
    granflow.solve(scene, method="transient", terms=[SideWallDissipation(WIDTHS[0], scene.material)])
    refused = ""
except ValueError as exc:            # the NumPy engine cannot carry a FiPy-only term
    refused = str(exc)
results = []
for W in WIDTHS:
    res = granflow.solve(scene, method="transient", engine="fipy", initial=plain,
                         terms=[SideWallDissipation(W, scene.material)], **MESH)
    results.append(dict(W=W, res=res))

rows = [f"{'none':>8} {plain.info['engine']:>6} {'yes' if plain.success else 'no':>3} "
        f"{plain.delta:8.4f} {plain.S:9.5f} {plain.info['steps']:6d}"]
for r in results:
    res = r["res"]
    rows.append(f"{r['W']:8g} {res.info['engine']:>6} {'yes' if res.success else 'no':>3} "
                f"{res.delta:8.4f} {res.S:9.5f} {res.info['steps']:6d}")

# --- output -------------------------------------------------------------------------
if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    print(f"Planar shearing h = {H:g}, V = {V:g}, g = {G:g}, with side walls W apart")
    print(f"{'W':>8} {'engine':>6} {'ok':>3} {'delta':>8} {'S':>9} {'steps':>6}")
    print("\n".join(rows))
    print(f"the NumPy engine on the same term: {refused}")
    fig, (ax_d, ax_S) = plt.subplots(1, 2, figsize=(9, 3.6))
    inv_W = [0.0] + [1.0 / r["W"] for r in results]
    states = [plain] + [r["res"] for r in results]
    ax_d.plot(inv_W, [s.delta for s in states], "o-")
    ax_S.plot(inv_W, [s.S for s in states], "s-")
    for ax, name in ((ax_d, r"thickness of the fast flow $\delta$"), (ax_S, "wall shear stress S")):
        ax.set_xlabel("1 / W (side walls W grain diameters apart)")
        ax.set_ylabel(name)
    fig.suptitle(f"planar h = {H:g}, V = {V:g}, g = {G:g}: side-wall dissipation (FiPy engine)")
    fig.tight_layout()
    OUTPUT.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE, dpi=120)
    print(f"figure: {FIGURE}")
