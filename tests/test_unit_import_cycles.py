"""No import cycle among the modules of ``designer`` and ``models`` (issue 19).

Every import statement counts, those inside functions included (grimp's graph, the one
import-linter checks its contracts on): a cycle hidden in a function is still two modules
that cannot be read, tested or moved one without the other. The last one was
sweeps/tables/build <-> prestart (prestart's workers imported the build's initializer); the
work of a worker is now sweeps/tables/chunks, which imports neither.
"""

import pytest

grimp = pytest.importorskip("grimp")  # comes with import-linter (the test extra)


def cycles(edges):
    """The strongly connected components of more than one module of the directed graph
    ``edges`` (module -> modules it imports), each sorted; Tarjan's algorithm, iterative."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_cycles_finds_a_cycle_and_only_cycles():
    """The finder itself, on graphs whose components are known."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set(), "c": {"b"}}) == []
    assert sorted(cycles({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c", "a"}})) == [
        ["a", "b"], ["c", "d"]]


def test_no_import_cycle_in_the_packages():
    graph = grimp.build_graph("designer", "models")
    modules = set(graph.modules)
    assert {"designer.sweeps.tables.build", "designer.sweeps.tables.prestart",
            "models.law"} <= modules
    edges = {m: set(graph.find_modules_directly_imported_by(m)) & modules for m in modules}
    assert cycles(edges) == []
