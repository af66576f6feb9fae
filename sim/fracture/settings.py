"""[fracture]: how edges break, tets fail and faces separate (sim.fracture.edges, sim.fracture.topology,
sim.world.World.step)."""
from __future__ import annotations

from dataclasses import dataclass

from fissure.sim.keys import Boolean, Choice, Integer, Real, key

LOAD_RULES = ("faces", "principal")


@dataclass(frozen=True)
class FractureSettings:
    enabled: bool = key(True, Boolean(), doc="whether edges may break")
    load_rule: str = key("faces", Choice(LOAD_RULES), ("edge_load", "traction_rule"),
                         doc="what loads an edge: `faces`, the largest normal traction on the tet faces it bounds "
                             "(each over its relative strength), so a tet breaks when one of its faces is pulled "
                             "apart; no face lies exactly across an arbitrary pull, so a body breaks first at 1 to "
                             "1.5 times its `strength` by how its lattice lies to the pull. `principal` scales each "
                             "tet's face tractions so that its most loaded face carries the tet's largest principal "
                             "stress (at most 3 times its own traction): the same faces break, and in tension a body "
                             "breaks first at its `strength` in any direction ([physics](physics.md#fracture)). The "
                             "built-in scenes' strengths were set with `faces`")
    max_break_fraction: float = key(1.0, Real(gt=0, le=1),
                                    doc="at most this fraction of the still-intact overloaded edges breaks per step, "
                                        "most overloaded first")
    fail_below: float = key(0.05, Real(ge=0, lt=1), ("failure_degradation", "f_fail"),
                            doc="a tet whose degradation f_e (Mandal et al. 2022 suppl. eq. 18) falls to this value has "
                                "failed: its faces come loose, so it leaves as debris instead of gluing separated "
                                "pieces through edges nothing stretches any more (0 = only the three-broken-edges rule)")
    fail_stretch: float = key(1.5, Real(gt=1), ("failure_stretch", "max_stretch"),
                              doc="a damaged tet (some edge broken) whose largest principal stretch exceeds this has "
                                  "failed, too: a tet hanging on an edge nothing stretches would otherwise be drawn "
                                  "out into a long spike; intact tets may stretch as far as their material lets them")
    rigid_debris: bool = key(True, Boolean(), ("rigid_chips",),
                             doc="a failed tet that has come loose (a chip of debris) leaves the implicit solve and "
                                 "flies as a rigid body (gravity, ground contact with friction, no bounce): as a stiff, "
                                 "very light body inside the solve its landing rotation and corner contacts stop Newton "
                                 "from converging once thousands of chips land; `false` keeps chips in the solve as "
                                 "elastic tets")
    random_graph: bool = key(True, Boolean(), ("random", "stochastic_impurities"),
                             doc="how impurities weaken edges: `true` draws per edge whether it is weak (probability "
                                 "= the impurity value, seeded, correlated over `strength_correlation_length` like the "
                                 "Weibull field), so cracks follow the impurity; `false` weakens every edge by its mean "
                                 "factor alike (Mandal et al. 2022 suppl. Sec. 6 compares both; "
                                 "[impurities](impurities.md))")
    redistribution_rounds: int = key(0, Integer(ge=0, le=1000), ("rounds", "redistribute"),
                                     doc="a step in which edges broke is solved again (same start, same forces), its "
                                         "new cracks opened, and the edges tested again, up to this many times: the "
                                         "load broken edges shed reaches their neighbours within the step, as the "
                                         "stress waves that carry it do in a fraction of dt, so a crack runs on from "
                                         "its first break instead of edges everywhere passing their strength under the "
                                         "next step's load. The slab uses 16 (it tears in two at the hinge's edge at "
                                         "every resolution: docs/benchmarks.md); 0 breaks once per step",
                                     range_text="0-1000")
    round_reach: float = key(0.0, Real(ge=0), ("local_rounds", "round_radius"),
                             doc="m, with redistribution rounds: a round solves again only the nodes within about this "
                                 "distance of the edges the last pass broke (as rings of tets, one per mean edge "
                                 "length), the rest held where the step's solve left them (0: the whole body). The load "
                                 "broken edges shed is felt near them first, and a round's solve is then a smaller one; "
                                 "a round that does not converge so is solved again whole. The far field relaxes in "
                                 "the next step: a pulled bar's load then falls over the step of its first break and "
                                 "the next instead of at once. The dry log uses 0.12: it splits "
                                 "as with whole-body rounds, in less time (docs/benchmarks.md)")
    nonlocal_length: float = key(0.0, Real(ge=0), ("nonlocal", "averaging_length", "characteristic_length"),
                                 doc="m: each intact edge's load (its largest relative face traction) is averaged over "
                                     "about this length of the intact edges around it before the break test "
                                     "(`round((L / mean edge length)^2)` passes of averaging with the edges of the "
                                     "tets around each edge, a diffusion whose reach grows as the square root of the "
                                     "passes). A crack that starts at a stress singularity (a clamp's edge, a notch, a "
                                     "re-entrant corner) then starts at a load that converges as the mesh is refined "
                                     "instead of the load of the element at the singularity, which grows with every "
                                     "refinement; in a uniform stress field the average is the local load, so "
                                     "strengths keep their meaning. A mesh coarser than the length gets no averaging. "
                                     "The slab uses 0.04; 0 is the edge's own load")
    separation_per_step: bool = key(False, Boolean(), ("per_step_separation",),
                                    doc="with redistribution rounds: decide which faces separate once per step, from "
                                        "the topology the step started with, instead of after each round from the "
                                        "separation so far, so that a crumb the rounds cut off piecemeal may keep any "
                                        "face the whole step opened (as if they had all broken at once; faces a round "
                                        "opened may then be glued again, their nodes joined at their mean position). "
                                        "The slab uses it: without it, crumbs a round cut off along the hinge's edge "
                                        "joined the big piece and were dragged through the stub. The dry log does not: "
                                        "with it, its split followed the grain on 55 % of its crack instead of 91 %")
