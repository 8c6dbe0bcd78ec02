"""The system graph: who feeds whom, in which order instances exchange and step, and loops.

Nodes are scalar ports ``(instance index, variable name)``. Edges are the connections
(output -> input) and, inside each instance, the direct-feedthrough dependencies declared in its
modelDescription (``ModelStructure/Outputs/Unknown@dependencies``; absent = depends on every
input, as FMI 2.0 says; an instance's ``feedthrough = false`` in the config removes them).

- An **algebraic loop** is a cycle in this port graph (a strongly connected component with more
  than one port). Instances that share loops form one *loop group*, stepped and iterated together.
- The **exchange order** is a topological order of instances over the connections whose source
  output has direct feedthrough: setting an instance's inputs and then reading its outputs in this
  order makes every value at a communication point consistent.
- The **Gauss-Seidel order** is a topological order over all connections; in a feedback loop
  (a cycle through outputs without feedthrough) instances keep their declaration order, unless
  ``simulation.order`` says otherwise.

Examples
--------
A chain ``a -> b -> c`` declared backwards, no feedthrough: the Gauss-Seidel order follows
the connections, not the declaration.

>>> from cosim.config.graph import Edge, build_graph
>>> chain = build_graph(
...     ["c", "b", "a"], [["y"], ["y"], ["y"]], [{"y": []}, {"y": []}, {"y": []}],
...     [Edge(2, "y", 1, "u"), Edge(1, "y", 0, "u")])
>>> chain.gs_units, chain.loops
([[2], [1], [0]], [])

Two instances whose outputs both depend on their inputs (undeclared dependencies mean all
inputs), fed back into each other: an algebraic loop, one loop group.

>>> names = ["a", "b"]
>>> g = build_graph(names, [["y"], ["y"]], [{"y": None}, {"y": None}],
...                 [Edge(0, "y", 1, "u"), Edge(1, "y", 0, "u")])
>>> g.loops[0].describe(names)
'a.y -> b.u -> b.y -> a.u -> a.y'
>>> g.units, g.gs_units
([[0, 1]], [[0, 1]])
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

PortNode = tuple[int, str]


@dataclass(frozen=True)
class Edge:
    """A scalar connection from instance ``src`` output ``y`` to instance ``dst`` input ``u``.

    Parameters
    ----------
    src : int
        Index of the source instance (declaration order).
    y : str
        The source's output variable (scalar FMI name, ``"q[1]"``).
    dst : int
        Index of the target instance.
    u : str
        The target's input variable.
    """

    src: int
    y: str
    dst: int
    u: str


@dataclass
class Loop:
    """An algebraic loop: ``cycle`` is one closed path of ports, ``instances`` the members.

    Parameters
    ----------
    cycle : list of (int, str)
        One shortest closed path through the loop's ports ``(instance index, variable)``,
        starting at the loop's lowest port; the last port leads back to the first.
    instances : list of int
        The indices of the instances the loop passes through, ascending.
    """

    cycle: list[PortNode]
    instances: list[int]

    def describe(self, names: Sequence[str]) -> str:
        """The cycle as ``"a.y -> b.u -> b.y -> a.u -> a.y"`` (closed: ends where it starts).

        Parameters
        ----------
        names : sequence of str
            Instance names by index.

        Returns
        -------
        text : str
            The ports of :attr:`cycle` joined by ``" -> "``, the first port repeated at the end.
        """
        path = [f"{names[i]}.{v}" for i, v in self.cycle] + [
            f"{names[self.cycle[0][0]]}.{self.cycle[0][1]}"
        ]
        return " -> ".join(path)


@dataclass
class SystemGraph:
    """The analysed graph of a system (see the module docstring); made by :func:`build_graph`.

    Instances are referred to by their index in ``names`` (declaration order).

    Parameters
    ----------
    names : list of str
        Instance names by index.
    feedthrough : list of dict of str to list of str
        Per instance: output -> the connected (or externally driven) inputs it depends on
        directly; an empty list means no direct feedthrough.
    loops : list of Loop
        The algebraic loops (default none).
    units : list of list of int
        The instances grouped into singles and loop groups (instances sharing a loop), sorted
        by their lowest index.
    exchange_order : list of int
        The order in which to set inputs and read outputs at a communication point.
    exchange_passes : int, default 1
        How many passes of the exchange in that order make every value consistent: 1 without
        feedthrough cycles between instances, plus one per feedthrough output inside them.
    gs_units : list of list of int
        The units in Gauss-Seidel order.
    """
    names: list[str]
    feedthrough: list[dict[str, list[str]]]  # per instance: output -> connected inputs it reads
    loops: list[Loop] = field(default_factory=list)
    units: list[list[int]] = field(default_factory=list)  # singles and loop groups
    exchange_order: list[int] = field(default_factory=list)
    exchange_passes: int = 1
    gs_units: list[list[int]] = field(default_factory=list)

    def has_feedthrough(self, i: int) -> bool:
        """Whether any output of instance ``i`` depends directly on a connected input.

        Parameters
        ----------
        i : int
            The instance's index.

        Returns
        -------
        feedthrough : bool
            True when at least one of its outputs has direct feedthrough.
        """
        return any(self.feedthrough[i].values())


def strongly_connected(n: int, succ: list[list[int]]) -> list[list[int]]:
    """Tarjan's SCCs (iterative); components come out in reverse topological order.

    Parameters
    ----------
    n : int
        Number of nodes, ``0..n-1``.
    succ : list of list of int
        ``succ[v]`` are the successors of node ``v``.

    Returns
    -------
    components : list of list of int
        The strongly connected components (a single node is one), sinks first.

    Examples
    --------
    >>> strongly_connected(3, [[1], [0], []])  # 0 <-> 1, and 2 alone
    [[1, 0], [2]]
    """
    index = [-1] * n
    low = [0] * n
    on = [False] * n
    stack: list[int] = []
    comps: list[list[int]] = []
    counter = 0
    for root in range(n):
        if index[root] != -1:
            continue
        work = [(root, 0)]
        while work:
            v, pi = work.pop()
            if pi == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on[v] = True
            recursed = False
            for j in range(pi, len(succ[v])):
                w = succ[v][j]
                if index[w] == -1:
                    work.append((v, j + 1))
                    work.append((w, 0))
                    recursed = True
                    break
                if on[w]:
                    low[v] = min(low[v], index[w])
            if recursed:
                continue
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on[w] = False
                    comp.append(w)
                    if w == v:
                        break
                comps.append(comp)
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return comps


def topological_units(
    n: int, edges: set[tuple[int, int]], units: list[list[int]]
) -> list[list[int]]:
    """Order ``units`` (disjoint node groups) topologically over ``edges`` between nodes.

    Cycles between units are broken by declaration order: among the units that are ready (or,
    when none is, among all remaining), the one with the lowest node index goes first.

    Parameters
    ----------
    n : int
        Number of nodes (kept for the call's symmetry with :func:`strongly_connected`).
    edges : set of (int, int)
        Directed edges ``(a, b)`` between nodes; edges inside one unit are ignored.
    units : list of list of int
        Disjoint groups of nodes covering every node an edge names.

    Returns
    -------
    order : list of list of int
        The units (each sorted) in topological order.
    """
    unit_of = {i: k for k, unit in enumerate(units) for i in unit}
    usucc: list[set[int]] = [set() for _ in units]
    for a, b in edges:
        ua, ub = unit_of[a], unit_of[b]
        if ua != ub:
            usucc[ua].add(ub)
    indeg = [0] * len(units)
    for s in usucc:
        for b in s:
            indeg[b] += 1
    remaining = set(range(len(units)))
    order: list[list[int]] = []
    while remaining:
        ready = [k for k in remaining if indeg[k] == 0] or list(remaining)
        k = min(ready, key=lambda u: min(units[u]))
        remaining.discard(k)
        order.append(sorted(units[k]))
        for b in usucc[k]:
            indeg[b] -= 1
    return order


def _find_cycle(start: int, members: set[int], succ: list[list[int]]) -> list[int]:
    """A shortest closed path from ``start`` back to itself inside ``members``."""
    prev: dict[int, int] = {}
    queue = deque([start])
    while queue:
        v = queue.popleft()
        for w in succ[v]:
            if w not in members:
                continue
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return path[::-1]
            if w not in prev:
                prev[w] = v
                queue.append(w)
    return [start]


def build_graph(
    names: list[str],
    outputs: list[list[str]],
    dependencies: list[dict[str, list[str] | None]],
    edges: list[Edge],
    feedthrough_override: list[bool | None] | None = None,
    external_inputs: list[set[str]] | None = None,
) -> SystemGraph:
    """Build the graph from instance names, their outputs, declared dependencies and connections.

    ``dependencies[i][y]`` are the inputs output ``y`` of instance ``i`` depends on (None = all).
    ``external_inputs[i]`` are inputs driven from outside the system (input files): no edges,
    but an output that depends on them has direct feedthrough all the same.

    Parameters
    ----------
    names : list of str
        Instance names, in declaration order (their index is how everything else refers to
        them).
    outputs : list of list of str
        Per instance, its output variables (scalar names).
    dependencies : list of dict of str to (list of str or None)
        Per instance, output -> the inputs it depends on directly (``[]``: none; ``None``: not
        declared, which FMI 2.0 says means every input).
    edges : list of Edge
        The scalar connections.
    feedthrough_override : list of (bool or None), optional
        Per instance, the config's ``feedthrough``: False removes every dependency, True makes
        every output depend on every connected input, None keeps the declared ones. Default:
        None for all.
    external_inputs : list of set of str, optional
        Per instance, the inputs driven from input files. Default: none.

    Returns
    -------
    graph : SystemGraph
        Loops, units, exchange order and passes, Gauss-Seidel order.
    """
    n = len(names)
    override = feedthrough_override or [None] * n
    connected_inputs: list[set[str]] = [set(s) for s in (external_inputs or [set()] * n)]
    for e in edges:
        connected_inputs[e.dst].add(e.u)
    ft: list[dict[str, list[str]]] = []
    for i in range(n):
        table: dict[str, list[str]] = {}
        for y in outputs[i]:
            if override[i] is False:
                dep: list[str] = []
            elif override[i] is True or dependencies[i].get(y) is None:
                dep = sorted(connected_inputs[i])
            else:
                dep = [u for u in dependencies[i][y] if u in connected_inputs[i]]
            table[y] = dep
        ft.append(table)

    # port graph
    node_id: dict[PortNode, int] = {}
    nodes: list[PortNode] = []

    def nid(p: PortNode) -> int:
        if p not in node_id:
            node_id[p] = len(nodes)
            nodes.append(p)
        return node_id[p]

    psucc_sets: dict[int, set[int]] = {}
    for e in edges:
        psucc_sets.setdefault(nid((e.src, e.y)), set()).add(nid((e.dst, e.u)))
    for i in range(n):
        for y, deps in ft[i].items():
            for u in deps:
                psucc_sets.setdefault(nid((i, u)), set()).add(nid((i, y)))
    psucc = [sorted(psucc_sets.get(k, ())) for k in range(len(nodes))]
    g = SystemGraph(names=list(names), feedthrough=ft)

    # algebraic loops, merged into groups by shared instances
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for comp in strongly_connected(len(nodes), psucc):
        if len(comp) < 2:
            continue
        members = set(comp)
        cycle = _find_cycle(min(comp), members, psucc)
        insts = sorted({nodes[c][0] for c in comp})
        g.loops.append(Loop([nodes[c] for c in cycle], insts))
        for a in insts[1:]:
            parent[find(a)] = find(insts[0])
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    g.units = sorted(groups.values(), key=min)

    # exchange order over feedthrough connections
    ft_edges = {(e.src, e.dst) for e in edges if ft[e.src].get(e.y)}
    singles = [[i] for i in range(n)]
    g.exchange_order = [u[0] for u in topological_units(n, ft_edges, singles)]
    isucc = [sorted({b for a, b in ft_edges if a == i}) for i in range(n)]
    cyclic = [c for c in strongly_connected(n, isucc) if len(c) > 1]
    g.exchange_passes = 1 + sum(
        sum(1 for i in c for deps in ft[i].values() if deps) for c in cyclic
    )

    # Gauss-Seidel order over all connections
    all_edges = {(e.src, e.dst) for e in edges}
    g.gs_units = topological_units(n, all_edges, g.units)
    return g


def order_units(units: list[list[int]], order: list[int]) -> list[list[int]]:
    """Units sorted by the position of their first member in a user-given instance order.

    Parameters
    ----------
    units : list of list of int
        Singles and loop groups of instance indices.
    order : list of int
        Every instance index, in the order the user gave (``simulation.order``).

    Returns
    -------
    ordered : list of list of int
        ``units`` sorted by the earliest position of any of their members in ``order``.
    """
    pos = {i: k for k, i in enumerate(order)}
    return sorted(units, key=lambda u: min(pos[i] for i in u))
