"""Component order for Gauss-Seidel coupling from the FMUs' declared output dependencies.

A connection ``A.y -> B.u`` forces "A before B" only when ``u`` has *direct feedthrough* in
B (some output of B depends on ``u`` in B's ``ModelStructure``): then B's outputs at the new
communication point are consistent only if B reads A's new ``y``. Connections into inputs
without feedthrough do not constrain the order (the component integrates them; either
order is a valid Gauss-Seidel sweep). So a motor (``M = f(omega)``) connected both ways
with a gear pair (outputs are states) is stepped after the gear pair.

The order is a topological sort of the forced edges (Kahn's algorithm, ties broken by
declaration order, so an unconstrained system keeps its declared order). A cycle of forced
edges is an algebraic loop: the strongly connected components (Tarjan) are condensed, the
condensation is sorted, the members of a loop keep their declaration order, and the loop
is reported (:class:`~gearfmu.cosim.errors.AlgebraicLoopWarning`); the master then resolves
it with the previous communication point's values.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass, field

__all__ = ["Ordering", "coupling_order", "strongly_connected"]


@dataclass(frozen=True)
class Ordering:
    """Result of :func:`coupling_order`.

    Attributes
    ----------
    order : tuple of str
        Component names in stepping order.
    loops : tuple of tuple of str
        Algebraic loops found (each in declaration order); empty if none.
    edges : tuple of (str, str, str)
        The forced edges ``(before, after, "A.y -> B.u")``.
    """

    order: tuple
    loops: tuple = ()
    edges: tuple = field(default=(), repr=False)

    @property
    def note(self) -> str | None:
        """Human-readable explanation of a fallback order, or None if there was no loop."""
        if not self.loops:
            return None
        parts = []
        for loop in self.loops:
            members = set(loop)
            via = [e[2] for e in self.edges if e[0] in members and e[1] in members]
            parts.append(f"{list(loop)} (via {', '.join(via)})")
        return ("direct-feedthrough (algebraic) loop among " + "; ".join(parts)
                + f"; using the order {list(self.order)}, the loop is resolved with the values "
                "of the previous communication point")


def strongly_connected(nodes, succ) -> list[list]:
    """Strongly connected components (Tarjan), each in the order of `nodes`."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]
    pos = {n: i for i, n in enumerate(nodes)}

    def visit(v):  # recursion depth = number of components: small
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in succ.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp, key=pos.__getitem__))

    for n in nodes:
        if n not in index:
            visit(n)
    return out


def coupling_order(names, forced_edges) -> Ordering:
    """Gauss-Seidel stepping order.

    Parameters
    ----------
    names : sequence of str
        Components in declaration order.
    forced_edges : iterable of (str, str, str)
        ``(source component, target component, label)`` for every connection into an input
        with direct feedthrough.

    Returns
    -------
    Ordering
    """
    names = list(names)
    pos = {n: i for i, n in enumerate(names)}
    edges = tuple(forced_edges)
    succ: dict[str, set] = {n: set() for n in names}
    for a, b, _ in edges:
        succ[a].add(b)
    sccs = strongly_connected(names, succ)
    loops = tuple(tuple(c) for c in sccs if len(c) > 1 or c[0] in succ[c[0]])
    loops = tuple(sorted(loops, key=lambda c: pos[c[0]]))
    group = {}
    for gi, comp in enumerate(sccs):
        for n in comp:
            group[n] = gi
    gsucc: dict[int, set] = {gi: set() for gi in range(len(sccs))}
    indeg = [0] * len(sccs)
    for a, b, _ in edges:
        ga, gb = group[a], group[b]
        if ga != gb and gb not in gsucc[ga]:
            gsucc[ga].add(gb)
            indeg[gb] += 1
    heap = [(pos[sccs[g][0]], g) for g in range(len(sccs)) if indeg[g] == 0]
    heapq.heapify(heap)
    order = []
    while heap:
        _, g = heapq.heappop(heap)
        order.extend(sccs[g])
        for h in gsucc[g]:
            indeg[h] -= 1
            if indeg[h] == 0:
                heapq.heappush(heap, (pos[sccs[h][0]], h))
    return Ordering(tuple(order), loops, edges)
