"""IPOPT settings and option declarations of `ipopt.IpoptDriver`: the IPOPT options it applies by default
(`DEFAULT_OPT_SETTINGS`) and for a multiplier warm start (`WARM_START_SETTINGS`), the return statuses it
counts as success and their names, and the driver's own options (`declare_driver_options`).
"""

#: IPOPT options applied unless the user sets them in ``driver.opt_settings``.
DEFAULT_OPT_SETTINGS = {
    'print_level': 0,
    'sb': 'yes',
    'max_iter': 3000,
    'tol': 1e-6,
    'constr_viol_tol': 1e-6,
    # The L-BFGS tail: the optimum is found long before the dual infeasibility reaches `tol`.
    # Stop ("Solved_To_Acceptable_Level") once, for 5 consecutive iterations, the constraints
    # are satisfied to 1e-6, the relative objective change is below 1e-7 and the overall error
    # is below 1e-2.  On the shuttle reentry (Radau 15x3) this cut 115 iterations to 71 with the
    # objective unchanged to 2e-9 (relative).
    'acceptable_tol': 1e-2,
    'acceptable_constr_viol_tol': 1e-6,
    'acceptable_obj_change_tol': 1e-7,
    'acceptable_iter': 5,
    'mu_strategy': 'adaptive',
    'bound_mult_init_method': 'mu-based',
    'nlp_scaling_method': 'gradient-based',
}

#: IPOPT options applied with the collocation Hessian (``hessian='collocation'`` or 'auto' where it applies) unless
#: the user sets them. Delta III, 18 starts (the automatic guess x (1 + 1e-7 N(0,1))): IPOPT's mu_init 0.1 took
#: 47 iterations on average and stopped once (seed 5) at another local optimum, 6910 kg instead of 7529.7 kg;
#: 1e-2 took 41 and found 7529.676 kg in all 18 (1e-4: 44, 18 of 18; mu_oracle 'loqo': 52, 18 of 18).
COLLOCATION_SETTINGS = {
    'mu_init': 1e-2,
}

#: IPOPT options of a multiplier warm start (`warm_start_multipliers`); opt_settings override them. The
#: small pushes keep the previous optimum (and its active bounds) where it is.
WARM_START_SETTINGS = {
    'warm_start_init_point': 'yes',
    'warm_start_bound_push': 1e-9,
    'warm_start_bound_frac': 1e-9,
    'warm_start_slack_bound_push': 1e-9,
    'warm_start_slack_bound_frac': 1e-9,
    'warm_start_mult_bound_push': 1e-9,
}

#: IPOPT return statuses treated as success (Solve_Succeeded, Solved_To_Acceptable_Level).
SUCCESS_STATUSES = (0, 1)

#: Human-readable names of IPOPT's ApplicationReturnStatus codes.
STATUS_NAMES = {
    0: 'Solve_Succeeded',
    1: 'Solved_To_Acceptable_Level',
    2: 'Infeasible_Problem_Detected',
    3: 'Search_Direction_Becomes_Too_Small',
    4: 'Diverging_Iterates',
    5: 'User_Requested_Stop',
    6: 'Feasible_Point_Found',
    -1: 'Maximum_Iterations_Exceeded',
    -2: 'Restoration_Failed',
    -3: 'Error_In_Step_Computation',
    -4: 'Maximum_CpuTime_Exceeded',
    -5: 'Maximum_WallTime_Exceeded',
    -10: 'Not_Enough_Degrees_Of_Freedom',
    -11: 'Invalid_Problem_Definition',
    -12: 'Invalid_Option',
    -13: 'Invalid_Number_Detected',
    -100: 'Unrecoverable_Exception',
    -101: 'NonIpopt_Exception_Thrown',
    -102: 'Insufficient_Memory',
    -199: 'Internal_Error',
}

#: the default of the driver option ``batched_totals`` (a benchmark switches it off to compare)
BATCHED_TOTALS = True

#: values of the driver option ``hessian``
HESSIAN_CHOICES = ('limited-memory', 'fd-colored', 'collocation', 'auto')


def declare_driver_options(options):
    """Declare the options of `IpoptDriver` (an OpenMDAO OptionsDictionary)."""
    options.declare('hessian', default='limited-memory', values=HESSIAN_CHOICES,
                    desc="'limited-memory' (IPOPT's L-BFGS); 'collocation': the exact Hessian of the "
                         "Lagrangian of a Dymos Radau NLP from its ODEs' per-node second derivatives "
                         "(_collocation_hessian; a ValueError says why where it does not apply); 'auto': "
                         "'collocation' where it applies, else 'limited-memory' (driver.hessian_used says "
                         "which); 'fd-colored': exact Hessian by colored forward differences of the "
                         "Lagrangian gradient (any model, one model run and Jacobian per color).")
    options.declare('hessian_fd_step', default=1e-7, lower=0.0,
                    desc="Relative finite-difference step (scaled space) for "
                         "hessian='fd-colored'.")
    options.declare('auto_coloring', types=bool, default=True,
                    desc='Declare total-derivative coloring automatically if the user '
                         'did not (needed for a sparse Jacobian).')
    options.declare('coloring', default='fast', values=('fast', 'openmdao'),
                    desc="How a dynamic total coloring (declared by the user or by "
                         "auto_coloring) is computed: 'fast' (sparsity from "
                         "sparsity_full_jacs Jacobians, vectorised greedy coloring) or "
                         "'openmdao' (Problem.get_total_coloring).")
    options.declare('sparsity_full_jacs', types=int, default=1, lower=1,
                    desc="Number of full total Jacobians used for the sparsity with "
                         "coloring='fast'.")
    options.declare('sparse_totals', types=bool, default=True,
                    desc="Compute a colored total Jacobian (forward, reverse or bidirectional) "
                         "straight into IPOPT's sparse values (SparseTotals) instead of "
                         "OpenMDAO's dense array (same numbers; False for the dense path).")
    options.declare('batched_totals', types=bool, default=BATCHED_TOTALS,
                    desc="With sparse_totals: solve all colors of a mode in one level-by-level "
                         "substitution (TriangularSolve.solve_many) instead of one linear solve per "
                         "color, once the first Jacobian showed the same numbers (to 1e-12).")
    options.declare('progress', default=None, allow_none=True,
                    desc="Callable(dict) called every progress_every IPOPT iterations with "
                         "keys iteration, objective (scaled), infeasibility (primal), "
                         "dual_infeasibility, mu.")
    options.declare('progress_every', types=int, default=10, lower=1,
                    desc="Iterations between two progress calls.")
    options.declare('warm_start_multipliers', types=bool, default=False,
                    desc="Start IPOPT from the previous run's constraint and bound multipliers "
                         "(warm_start_init_point) when the NLP has the same sizes: for re-solves "
                         "of one problem after a small change (EIF surrogate update, new wind).")
    options.declare('reuse_structure', types=bool, default=True,
                    desc="Run again without a new setup: reuse the previous run's dynamic total "
                         "coloring and Jacobian structure (the same design variables and responses) "
                         "instead of computing them again (OpenMDAO forgets them at every run_driver).")
    options.declare('print_results', types=bool, default=True,
                    desc='Print a one-line summary of the IPOPT result.')
