"""Sequential convex programming for the exponential time scaling (paper Sec. IV).

One :func:`solve` call runs through the modules in this order:

- :mod:`~jointtime.scp.options`: :class:`Options` (retime's ``**options``),
  :class:`ScpInfo`, and the named values that cross modules (:class:`Boundary`,
  :class:`Solution`);
- :mod:`~jointtime.scp.grid`: the unit path, the end cells and rest ramps, the grid,
  the sample points and their maps, the time quadrature (cached per grid);
- :mod:`~jointtime.scp.guess`: the first iterate (caps, bang-bang, jerk filter);
- :mod:`~jointtime.scp.problem`: :class:`Problem`, the rows, the objective and the
  dense check of one method on one grid; :mod:`~jointtime.scp.shape`, the rows that
  make a moving end leave like a rest ramp;
- :mod:`~jointtime.scp.loop`: the iteration (linearise, solve, accept, refine,
  decide) and :func:`solve`;
- :mod:`~jointtime.scp.failure`: boundary states against the limits, and the one
  verdict when no profile is found (:class:`~jointtime.errors.InfeasibleError` or
  :class:`~jointtime.errors.SolverError`).

``docs/architecture.md`` draws the modules and one ``retime`` call's path.
"""

from .failure import check_boundary
from .grid import UnitPath, cached_grids, clear_grid_cache
from .guess import below_cell_caps, double_s_peak_speed, jerk_bound_double_s, moving_average
from .loop import solve, solve_in_window
from .options import OBJECTIVES, Boundary, Options, ScpInfo, Solution
from .problem import WINDOW_CELLS, WINDOW_FRACTION, WINDOW_MIN_CELLS, Problem


__all__ = ["OBJECTIVES", "Boundary", "Options", "Problem", "ScpInfo", "Solution", "UnitPath", "WINDOW_CELLS",
           "WINDOW_FRACTION", "WINDOW_MIN_CELLS", "below_cell_caps", "cached_grids", "check_boundary",
           "clear_grid_cache", "double_s_peak_speed", "jerk_bound_double_s", "moving_average", "solve",
           "solve_in_window"]
