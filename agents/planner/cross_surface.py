"""Another surface's gaits, planned with where their model on this surface is known (issue 22).

Each surface's library names its translation gaits ``T1..TN`` after its own BILP, so the
same label points elsewhere on each surface: the three-limb black mat's ``T1`` (states
8, 2) walks at +88 degrees in the body frame, the whiteboard's ``T1`` (states 6, 4) at -15.
A plan that may only use a surface's own gaits there must turn at every boundary
(rotate-then-translate: some 100 degrees at 5.3 degrees a cycle, one way only, about 20
cycles) and turn again on the way out, which is where ``strip3``'s ``truth`` arm lost its
cycles against ``one`` (docs/surfaces.md, "Evaluation").

A library holds, besides its own gaits, role ``other`` models: another surface's gait (the
same states) as it moves on *this* surface, composed from this surface's primitives exactly
as its own gaits are (the notes say so; the simulator walks the same primitives).
:func:`cross_surface_library` makes those lattice candidates on this surface where the gait
is a translation gait of the surface it comes from: a step on the whiteboard may go on with
the mat's gait, or the carpet's, predicted with the whiteboard's model of it, instead of
turning. Every surface of the libraries lends its gaits, not only the map's: on ``strip3``
(mat and whiteboard) the gait that crosses without turning is the carpet's T1 (states 6, 3;
0.99 cm a cycle on the mat, 0.75 on the whiteboard, at 131 and 154 degrees): lending only
the map's two surfaces' gaits leaves the first plan at the old 156 cycles, against 84.

The candidates are ranked as every other (C_go, plus the excess time across surfaces). The
surface's **speed** for the cost-to-go stays its own library's fastest translation
(:func:`agents.planner.surface_map.surface_speed` of the library as shipped): with the lent
gaits the mat's speed on ``patch3_mat`` rises from 0.52 to 0.63 of the carpet's and the plan
runs over the patch (23 predicted points on it against 10), which is the "around where it
is slower" that patch world is there to show. The planner applies all this only to a map of
several surfaces (:meth:`agents.planner.planner.Planner._lattice`), so every one-surface
plan is today's, bit for bit (a one-surface floor could gain from the lent gaits too; that
would change the pinned plans and is left alone).
"""

from __future__ import annotations

import dataclasses

from common.gaits import GaitLibraries, GaitLibrary

__all__ = ["cross_surface_library", "foreign_translations"]


def foreign_translations(libraries: GaitLibraries, surface: str, among=None) -> list[str]:
    """The names, in ``surface``'s library, of its role ``other`` gaits whose states are a
    translation gait of another surface's library (of the surfaces ``among``, default all,
    which is what the planner uses) and none of ``surface``'s own gaits (a rotation's
    ``other`` model, e.g. the carpet's R on the mat, is no translation)."""
    own = libraries[surface]
    mine = {tuple(g.states) for g in own if g.role != "other"}
    others = libraries.surfaces if among is None else list(among)
    theirs = {tuple(g.states) for s in others if s != surface for g in libraries[s].translations}
    return [
        g.name
        for g in own
        if g.role == "other" and tuple(g.states) in theirs and tuple(g.states) not in mine
    ]


def cross_surface_library(libraries: GaitLibraries, surface: str, among=None) -> GaitLibrary:
    """``surface``'s library with :func:`foreign_translations` (of the surfaces ``among``,
    default all) as translation gaits (after
    its own, in file order; names, states and models unchanged, so a plan step names a gait
    the library holds and the supervisor sends its states). The library itself when it has
    none."""
    lib = libraries[surface]
    names = foreign_translations(libraries, surface, among)
    if not names:
        return lib
    gaits = dict(lib.gaits)
    for n in names:  # re-inserted last: the table's own translations keep their indices
        g = gaits.pop(n)
        gaits[n] = dataclasses.replace(g, role="translation")
    return dataclasses.replace(lib, gaits=gaits)
