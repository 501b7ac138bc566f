"""One pair at one share, in the plane or in space: the design a sweep or a rule runs."""

from designer.gains.pair import design as design_plane


def design_pair(scenario, *, program=None, share=None, phase2=True, warm=None,
                validate="rk4"):
    """The pair design of :mod:`designer.gains.pair` (planar) or :mod:`designer.gains.space`
    (3D), by the scenario's dimension. ``validate`` chooses the validation flight: "rk4" (the
    adaptive RK4, the default) or "precise" (scipy's DOP853 at tight tolerances)."""
    if scenario.dimension == 3:
        from designer.gains.space import design_space  # a 2D pair's does not load 3D

        return design_space(scenario, program=program, share=share, phase2=phase2, warm=warm,
                            validate=validate)
    return design_plane(scenario, program=program, share=share, phase2=phase2, warm=warm,
                        validate=validate)
