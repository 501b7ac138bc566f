"""Which pairs of a fleet can meet at all: the reachable pairs and their clusters (issue 23).

Within a look-ahead horizon T, a UAV flying at its speed s, whatever it turns (its g-limit
only bounds how fast), stays in the disk of radius s*T around where it started: the disk is
the reach of every path of length s*T, and a g-limited path is one of them. Two UAVs i, j can
therefore come within their required separation r_i + r_j during the horizon only if

    |p_j - p_i| <= (s_i + s_j) * T + r_i + r_j                      (reachable pair)

and a pair beyond that bound is at least r_i + r_j apart over [0, T] under any manoeuvre the
design could give it: it needs neither a constraint in the joint allocation nor a close
flight in the validation. The pairs within the bound are found with a k-d tree
(:class:`scipy.spatial.cKDTree`, ``query_pairs`` at the largest bound of the fleet, each
candidate then checked with its own speeds and radii), so the cost follows the neighbours,
not the square of the fleet. The connected components of the reachable-pair graph are the
fleet's **clusters**: no manoeuvre of one cluster can bring it within reach of another
during the horizon, so each can be allocated and designed on its own.

The bound is a disk, the tightest set that holds under *any* turn over horizons beyond a
U-turn (at 250 m/s and 3 g a half turn takes 27 s); it does not use the g-limits to shrink
it, which keeps it a safe superset.
"""

import numpy as np

#: The look-ahead horizon (s) of a fleet design: conflicts are judged, constrained and
#: flown closely for the pairs that can meet within it (BlueSky's conflict detection looks
#: 300 s ahead; every example fleet meets within 100 s; at one UAV per 175 km² a 120 s
#: horizon leaves ~30 reachable partners per UAV, 300 s ~300).
HORIZON_S = 120.0


def reach_m(speeds_mps, radii_m, horizon_s):
    """Per UAV: how far from its start it can be during the horizon, plus its radius."""
    return np.asarray(speeds_mps, float) * float(horizon_s) + np.asarray(radii_m, float)


def reachable_pairs(positions_m, speeds_mps, radii_m, horizon_s=HORIZON_S):
    """Every pair (i, j), i < j, that can come within r_i + r_j during the horizon (module
    notes), sorted as :func:`~designer.solver.allocation.pairs_of` orders them.

    Parameters
    ----------
    positions_m : array_like, shape (n, 2) or (n, 3)
    speeds_mps, radii_m : array_like, shape (n,)
    horizon_s : float
        The look-ahead T (s), > 0.

    Returns
    -------
    list of (int, int)
    """
    from scipy.spatial import cKDTree  # only when screening

    if not horizon_s > 0.0:
        raise ValueError(f"`horizon_s` must be > 0, got {horizon_s!r}")
    p = np.asarray(positions_m, float)
    n = len(p)
    if n < 2:
        return []
    reach = reach_m(speeds_mps, radii_m, horizon_s)
    # every candidate within twice the largest reach, then each pair with its own
    cand = cKDTree(p).query_pairs(2.0 * float(np.max(reach)) * (1.0 + 1e-12),
                                  output_type="ndarray")
    if len(cand) == 0:
        return []
    i, j = np.minimum(cand[:, 0], cand[:, 1]), np.maximum(cand[:, 0], cand[:, 1])
    dist = np.linalg.norm(p[j] - p[i], axis=1)
    keep = dist <= reach[i] + reach[j]
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    return [(int(a), int(b)) for a, b in zip(i[order], j[order], strict=True)]


def clusters(n, pairs):
    """The connected components of the graph of ``pairs`` over n UAVs: a list of sorted
    index lists, ordered by their first UAV (a UAV in no pair is a cluster of its own)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if not pairs:
        return [[k] for k in range(n)]
    a = np.asarray(pairs, dtype=np.int64)
    g = coo_matrix((np.ones(len(a)), (a[:, 0], a[:, 1])), shape=(n, n))
    _, label = connected_components(g, directed=False)
    groups = {}
    for k, lab in enumerate(label):
        groups.setdefault(int(lab), []).append(k)
    return sorted(groups.values(), key=lambda c: c[0])
