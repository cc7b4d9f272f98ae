"""Every tuning knob of the phase-based planner, in one documented object (TOWR's Parameters).

Robot constants (mass, M_I, p_bar, epsilon, safety distance, grip limit) are *not* here: they
come from :func:`eva_gym.robot.robot_info`. What is here are the modelling choices the paper
leaves open, each with its trade-off.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

CONTACT_MODELS = ("pyramid", "grip", "none")
FIRST_HANDS = ("auto", "left", "right")
HESSIANS = ("limited-memory", "exact")
EVENT_ORDERS = ("alternate", "overlap")
MU_STRATEGIES = ("adaptive", "monotone")
MU_ORACLES = ("quality-function", "loqo", "probing")
MUMPS_ORDERS = (0, 2, 3, 4, 5, 6, 7)
LINEAR_SOLVERS = ("mumps", "spral", "ma27", "ma57", "ma77", "ma86", "ma97")
HSL_SOLVERS = ("ma27", "ma57", "ma77", "ma86", "ma97")


class PlannerParameterError(ValueError):
    """A planner parameter is out of range; the message names the field and the allowed values."""


@dataclass(frozen=True)
class PlannerParameters:
    """Formulation and solver settings of :func:`baselines.planner.solve.plan_scenario`."""

    constraints: tuple = ("boundary", "grasp_on_graspable", "no_force_in_swing", "swing", "durations", "dynamics",
                          "workspace_box", "safety_distance", "rail_clearance", "force_limits")
    """The NLP's constraint families, in the order they are built (their rows of g in that order):
    names of :data:`baselines.planner.families.CONSTRAINTS`, whose docstrings give each one's
    equation and units. The list is data, as TOWR's ``Parameters::constraints_``: leaving a family
    out drops its rows (or leaves its variables unbounded)."""
    costs: tuple = ("eq9", "force_regularization", "angular_momentum", "swing_lift", "force_rate")
    """The NLP's cost families, summed in this order: names of
    :data:`baselines.planner.families.COSTS` (the segment costs, eq9, force_regularization and
    angular_momentum, enter as one sum at the first of them)."""
    segments_per_interval: int = 2
    """Polynomial pieces (cubic force Hermite segments) per event interval. The paper uses three
    cubics per phase; a hand's phase here spans one to three intervals, so 2 gives 2-6 pieces."""
    sample_dt_s: float = 0.1
    """Target spacing of the dynamics and constraint samples (the paper checks every 0.1 s). Each
    segment's attitude is collocated by Hermite-Simpson over ceil(initial segment duration /
    sample_dt_s) sample intervals (at least 2); Eq. 13 is imposed at every sample boundary and
    midpoint, Eq. 20 at every boundary. A segment may stretch to twice its initial sample
    spacing, no more: longer sample intervals let the optimizer hide torque between collocation
    points, which the dense 1 ms re-integration then exposes as attitude drift."""
    force_rate_weight: float = 1e-3
    """Weight on the integral of |df/dt|^2 (N^2/s), added to Eq. 9 as a regulariser: it removes
    the flat directions in the force rates (fewer IPOPT iterations) and keeps the force smooth
    between samples. Small against Eq. 9's force term at the paper's weights."""
    force_regularization_weight: float = 1e-3
    """Weight on |f|^2 for every axis (added to Eq. 9): with the paper's weights sigma_i3 = 0 the
    normal force is otherwise free, and the optimizer parks large opposing normal forces in the
    friction budget."""

    contact_model: str = "pyramid"
    """'pyramid': Eq. 18's linearised friction pyramid about the surface normal, made two-sided by
    the gripper's clamp (the jaws can pull up to RobotInfo.grip_force_limit_N along -n, and the
    clamp adds that much normal load to the friction budget); 'grip': each world component of
    the contact force bounded by grip_force_limit_N / sqrt(3), i.e. a box inside the latch's slip
    sphere |f| <= grip_force_limit_N; 'none': no force limit. Forces are cubic Bezier pieces, so
    these linear limits on control points hold for every t (convex hull), not only at samples."""
    mu: float = 0.5
    """Static friction coefficient for 'pyramid'. 0.5 is the low end of rubber-pad-on-metal
    Coulomb coefficients: a conservative choice for a gripper pad on an anodised rail."""
    force_zero_at_transitions: bool = True
    """Contact force and its rate are zero when a grasp starts and ends: the torso acceleration
    is then C1 and a tracking controller never sees a force step. Costs some force capacity in
    short double-support intervals."""

    double_support_min_s: float = 0.1
    """Lower bound on every interval in which both hands hold (may be near zero: the paper lets
    phases overlap freely; a small floor keeps the sub-segments from degenerating)."""
    final_hold_min_s: float = 0.0
    """Floor on the last interval (both hands holding at the goal), s; 0: double_support_min_s
    alone. Eq. 9 pulls the last swing late, so a plan's last grasp lands 0.2 s before T: an
    executed torso that lags has no time left to settle. Measured (2026-12-18, the expert's
    DEFAULT_EXPERT, StartKick, seeds 1000..1019) with the box_centre cost on: along_rail 0.95
    at 0.8 s against 0.20 at 0; multi_rail 0.15 against 0.50; on the first 30 test-suite tasks 17
    reached against 20 (box_centre alone). Off by default (the default NLP is unchanged)."""
    swing_min_s: float = 0.25
    """Floor on a swing's duration. With free durations and nothing else costing a swing,
    swings collapse to their bound, so the real bound is swing_speed_max_mps."""
    swing_speed_max_mps: float = 0.6
    """What an arm can do: the swing's peak hand speed (1.5 |p_b - p_a| / dT for the smooth
    step) is at most this, so a long swing takes proportionally longer."""
    angular_momentum_weight: float = 0.1
    """Weight on the integral of |L|^2 ((N m s)^2 s), added to Eq. 9: the paper's cost leaves the
    torso's rotation free, and without this the plan rolls and pitches by +-0.3 rad on
    along_rail to save a little force."""
    swing_max_s: float = 3.0
    """Upper bound on a swing."""
    swing_lift_min_m: float = 0.03
    """Minimum height of the swing's mid-point above the straight chord (clears the rail)."""
    swing_lift_max_m: float = 0.08
    """Maximum lift, and the bound on the lateral bulge of a swing."""
    swing_lift_weight: float = 1.0
    """Weight on |lift|^2 (m^2) per swing (the swing_lift cost family): the lift only has to clear
    the rail, so the cost picks the smallest lift the bounds allow instead of leaving a flat
    direction for IPOPT."""
    rail_end_margin_m: float = 0.03
    """Grasp points stay this far from a rail's ends."""
    box_margin_m: float = 0.01
    """Eq. 13's box is shrunk by this much at the samples so that it holds between them too."""

    box_centre_weight: float = 10.0
    """Weight of the optional box_centre cost family (used only when ``costs`` lists it): the
    mean squared Eq. 13 residual over the box's half extent, per hand (see
    :class:`baselines.planner.families.BoxCentreCost` for what it measured)."""

    safety_margin_m: float = 0.005
    """Eq. 20's safety distance is raised by this much at the samples (holds between them too)."""

    first_hand: str = "auto"
    """Which hand swings first. Swings alternate between hands (merged event timeline, no two
    swings overlapping). 'auto' tries both orders as part of the discrete grasp-sequence search."""
    event_orders: tuple = ("alternate",)
    """Event orders the search may use, in order of preference: 'alternate' (a hand always
    holds) and/or 'overlap' (flights: the second hand leaves before the first lands). 'overlap'
    is implemented but off by default: on surface with N = 2 (which needs a flight) IPOPT
    reported Infeasible_Problem_Detected from our seed, so it only added solve time."""
    max_candidates: int = 4
    """How many ranked (first hand, rail sequence) candidates the search may solve."""
    stop_at_first_success: bool = True
    """Stop the discrete search at the first candidate IPOPT solves. False solves every
    candidate (up to max_candidates) and keeps the one with the lowest Eq. 9 cost."""

    hessian: str = "exact"
    """'exact' (CasADi's exact Hessian of the Lagrangian: ~40-130 IPOPT iterations, but several
    seconds to build symbolically, once per NLP structure) or 'limited-memory' (L-BFGS: quick to build, cheaper
    iterations, but it did not converge on along_rail within 500 iterations)."""
    mu_strategy: str = "adaptive"
    """IPOPT's barrier update. 'adaptive' took along_rail from ~130 to 35-50 iterations: with
    'monotone' the first ~100 iterations crawl at step sizes ~1e-3 while mu sits at 0.1, the
    seed's attitude/momentum defects blocking the filter."""
    mu_oracle: str = "loqo"
    """IPOPT's oracle for the adaptive barrier ('quality-function', 'loqo', 'probing'). LOQO's
    rule needs no extra linear solves per iteration; the quality function spent ~60 % of
    IPOPT's own time in them (along_rail: 43 iterations in 1.2 s against 49 in 1.9 s)."""
    linear_solver: str = "mumps"
    """IPOPT's sparse symmetric indefinite solver for its KKT systems. 'mumps' and 'spral' ship
    with the casadi wheel; the HSL solvers ('ma27', 'ma57', 'ma77', 'ma86', 'ma97') need an HSL
    library that IPOPT loads at run time (``hsllib``), which this project cannot ship (HSL's
    licence). Measured on this 2-core machine, 2026-12-17, cold along_rail, 43 iterations in
    every case: MUMPS 1.2-1.7 s, SPRAL (no scaling, METIS order, one thread) 3.6-4.4 s.
    Where the time goes, and why an HSL solver is the lever left here: a factorisation of
    along_rail's KKT matrix (6331 rows, 187k nonzeros) needs only 4.8 Mflop with 134k
    nonzeros in L (minimum-degree order), yet MUMPS takes about 8.5 ms for it, 72 times per
    solve: its multifrontal overhead, not arithmetic. HSL solvers were not measured (none is
    installed here). A solver IPOPT cannot load ends the task at once with a reason."""
    hsllib: str = ""
    """File name or path of the HSL library for an HSL ``linear_solver`` (IPOPT's ``hsllib``);
    empty: IPOPT's default name, libhsl.so, found on the loader path."""
    mumps_pivot_order: int = 0
    """MUMPS fill-reducing ordering (0 AMD, 2 AMF, 5 METIS, 6 QAMD, 7 automatic): AMD was the
    fastest on these KKT systems (~15 % below automatic on along_rail)."""
    mumps_scaling: bool = False
    """MUMPS's own matrix scaling (IPOPT's mumps_permuting_scaling 7 and mumps_scaling 77 when
    True; 0 and 0 when False). Off: the same iterations on consistency, along_rail and
    multi_rail (49, 43, 84), solves 10-20 % faster (median of 3: 0.42 / 1.01 / 3.96 s against
    0.51 / 1.25 / 4.34 s), and no second MUMPS thread spinning through every factorisation (with
    it, CPU time was twice the wall time on this 2-core machine)."""
    mumps_mem_percent: int = 100
    """MUMPS workspace headroom over its own estimate, % (IPOPT's mumps_mem_percent; IPOPT's
    default is 1000). MUMPS allocates that workspace afresh at every factorisation, and the
    operating system zero-fills every page it touches: on multi_rail, 1000 % cost 541k page
    faults (1.5 s of system time) in one 84-iteration solve, 100 % 83k; the solve took 3.6-4.2 s
    against 4.0-4.3 s (three alternating runs each). Too little headroom is not an error: IPOPT
    doubles it and refactorises when MUMPS asks (a 20 % start did so twice on multi_rail)."""
    max_cpu_time_s: float = 60.0
    """IPOPT max_cpu_time per NLP solve: an infeasible task ends with a reason within this."""
    max_iter: int = 500
    replan_max_iter: int = 60
    """IPOPT max_iter of a warm-started replan: one that needs more is of no use to a receding
    horizon (from its own state a replan takes 1-5 iterations, from a perturbed one a median of
    10-13 on along_rail and multi_rail, 52 on consistency; the infeasible ones ran to hundreds
    before IPOPT said so)."""
    replan_max_cpu_time_s: float = 2.0
    """IPOPT max_cpu_time of a warm-started replan, s."""
    replan_mu_init: float = 1e-5
    """IPOPT mu_init of a warm-started replan (its barrier stays monotone from there): small, so
    that a replan from the plan's own state stays at its optimum. From a perturbed state a larger
    barrier trades speed for success. Measured 2026-12-12 on the perturbed replans of
    benchmarks.planner (success over the interior nodes, median iterations of the successes):

    ========== ===================== ===================== =====================
    mu_init    consistency           along_rail            multi_rail
    ========== ===================== ===================== =====================
    1e-5       3 / 8, 52             15 / 24, 13           23 / 32, 10
    1e-2       4 / 8, 33             17 / 24, 21           24 / 32, 19.5
    1e-1       4 / 8, 28.5           17 / 24, 24           24 / 32, 18
    ========== ===================== ===================== =====================

    From the plan's own state all three stay at 1-5 iterations."""
    replan_acceptable_iter: int = 1
    """IPOPT acceptable_iter of a warm-started replan: stop at the first iterate within
    ``acceptable_tol`` (and ``replan_acceptable_constr_viol_tol``) instead of waiting for ``tol``
    over 15 of them. From its own state at T/2, consistency then took 5 iterations (0.05 s)
    instead of 45 (0.43 s: 40 of them spent in line-search backtracking after the barrier fell
    to 1e-7, the plan already optimal), along_rail 1 instead of 4; the replanned cost moved by
    3e-6 (relative), the dense violations not at all, and the perturbed replans of
    benchmarks.planner succeeded as often or more (consistency 3 / 8 against 2 / 8, along_rail
    15 / 24 both). The dense 1 ms check still decides success. 0 turns the early stop off."""
    replan_retry: bool = True
    """A replan that fails warm (exact goal, then terminal set) is tried a last time in its terminal
    set from the same primal point with IPOPT's own adaptive barrier and no multipliers, capped
    at ``replan_retry_max_iter`` and ``replan_max_cpu_time_s``. That solver is built the first time a
    task needs it (seconds, once per NLP structure and process). Measured 2026-12-21 on the
    hand-yaw expert's visited states of along_rail (results/planner/README.md, "Receding horizon"):
    from perturbed states the cold barrier solved twice as many as the warm one."""
    replan_retry_max_iter: int = 150
    """IPOPT max_iter of a replan's retry (:attr:`replan_retry`)."""
    replan_goal_tol_m: float = 0.01
    """A replan's terminal set, position: the replanned CoM ends within this distance of the goal
    (m) instead of on it (the first plan ends on it exactly). With the terminal rest and attitude
    sets below, it is what makes the late replans of an executed crawl solvable: there a grasp
    latched 7-15 mm along its rail from the planned point leaves the final double support's
    forces no freedom to end exactly at rest on the goal (measured 2026-12-21 on the hand-yaw
    expert's visited states of along_rail, t = 8 and 9 s of 10: 0 of 8 replans from the plan's own
    state with the executed holds solved with the exact goal, 6 of 8 with the set;
    results/planner/README.md, "Receding horizon"). 0 keeps the exact goal."""
    replan_goal_tol_rad: float = 0.02
    """A replan's terminal set, attitude: each Euler angle within this of the goal's (rad)."""
    replan_rest_tol_mps: float = 0.01
    """A replan's terminal set, CoM velocity at T: at most this (m/s)."""
    replan_rest_tol_Nms: float = 0.3
    """A replan's terminal set, angular momentum about the CoM at T: at most this (N m s; with the
    nominal inertia a torso turning at about 0.1 rad/s, which the two held grips stop)."""
    replan_acceptable_constr_viol_tol: float = 1e-6
    """IPOPT acceptable_constr_viol_tol of a warm-started replan (IPOPT's default, 0.01, would
    let an early stop leave a constraint row off by up to 1 cm or 10 mN)."""
    tol: float = 1e-6
    acceptable_tol: float = 1e-4
    print_level: int = 0
    """IPOPT print level (0 silent, 5 the usual log)."""
    check_dt_s: float = 0.001
    """Dense verification step on the returned polynomials (the issue asks for 1 ms)."""
    violation_tol: float = 1e-3
    """A plan counts as a success only if every densely checked violation is below this
    (m, N, rad or s depending on the constraint; see Plan.violations)."""

    def __post_init__(self) -> None:
        def pos(name):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise PlannerParameterError(f"PlannerParameters.{name}: must be a positive number, got {v!r}")

        for name in ("sample_dt_s", "swing_min_s", "swing_speed_max_mps", "swing_max_s", "max_cpu_time_s",
                     "replan_max_cpu_time_s", "replan_acceptable_constr_viol_tol", "replan_mu_init", "tol",
                     "acceptable_tol", "check_dt_s", "violation_tol", "double_support_min_s"):
            pos(name)
        for name in ("replan_goal_tol_m", "replan_goal_tol_rad", "replan_rest_tol_mps", "replan_rest_tol_Nms",
                     "mu", "angular_momentum_weight", "force_rate_weight", "force_regularization_weight", "swing_lift_min_m", "swing_lift_max_m", "swing_lift_weight", "rail_end_margin_m", "box_margin_m", "box_centre_weight", "final_hold_min_s", "safety_margin_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise PlannerParameterError(f"PlannerParameters.{name}: must be a number >= 0, got {v!r}")
        for name in ("mumps_mem_percent", "replan_acceptable_iter"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
                raise PlannerParameterError(f"PlannerParameters.{name}: must be an integer >= 0, got {v!r}")
        for name in ("segments_per_interval", "max_candidates", "max_iter", "replan_max_iter", "replan_retry_max_iter"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise PlannerParameterError(f"PlannerParameters.{name}: must be an integer >= 1, got {v!r}")
        if self.contact_model not in CONTACT_MODELS:
            raise PlannerParameterError(
                f"PlannerParameters.contact_model: {self.contact_model!r}; allowed: {', '.join(CONTACT_MODELS)}")
        if self.mu_strategy not in MU_STRATEGIES:
            raise PlannerParameterError(
                f"PlannerParameters.mu_strategy: {self.mu_strategy!r}; allowed: {', '.join(MU_STRATEGIES)}")
        if self.mu_oracle not in MU_ORACLES:
            raise PlannerParameterError(
                f"PlannerParameters.mu_oracle: {self.mu_oracle!r}; allowed: {', '.join(MU_ORACLES)}")
        for name in ("mumps_scaling", "replan_retry"):
            if not isinstance(getattr(self, name), bool):
                raise PlannerParameterError(f"PlannerParameters.{name}: must be True or False, got {getattr(self, name)!r}")
        if self.linear_solver not in LINEAR_SOLVERS:
            raise PlannerParameterError(
                f"PlannerParameters.linear_solver: {self.linear_solver!r}; allowed: {', '.join(LINEAR_SOLVERS)}")
        if not isinstance(self.hsllib, str):
            raise PlannerParameterError(f"PlannerParameters.hsllib: must be a string (a file name or path), got {self.hsllib!r}")
        if self.mumps_pivot_order not in MUMPS_ORDERS:
            raise PlannerParameterError(
                f"PlannerParameters.mumps_pivot_order: {self.mumps_pivot_order!r}; allowed: {MUMPS_ORDERS}")
        if self.hessian not in HESSIANS:
            raise PlannerParameterError(f"PlannerParameters.hessian: {self.hessian!r}; allowed: {', '.join(HESSIANS)}")
        if self.first_hand not in FIRST_HANDS:
            raise PlannerParameterError(
                f"PlannerParameters.first_hand: {self.first_hand!r}; allowed: {', '.join(FIRST_HANDS)}")
        from .families import CONSTRAINTS, COSTS

        for name, registry in (("constraints", CONSTRAINTS), ("costs", COSTS)):
            names = getattr(self, name)
            if not isinstance(names, (list, tuple)) or not all(isinstance(n, str) and n in registry for n in names) \
                    or len(set(names)) != len(names):
                raise PlannerParameterError(f"PlannerParameters.{name}: {names!r}; allowed: a list of distinct names "
                                            f"of {', '.join(registry)}")
            object.__setattr__(self, name, tuple(names))
        orders = tuple(self.event_orders)
        if not orders or any(o not in EVENT_ORDERS for o in orders):
            raise PlannerParameterError(f"PlannerParameters.event_orders: {self.event_orders!r}; allowed: {', '.join(EVENT_ORDERS)}")
        object.__setattr__(self, "event_orders", orders)
        if self.swing_max_s < self.swing_min_s:
            raise PlannerParameterError("PlannerParameters.swing_max_s: must be >= swing_min_s")
        if self.swing_lift_max_m < self.swing_lift_min_m:
            raise PlannerParameterError("PlannerParameters.swing_lift_max_m: must be >= swing_lift_min_m")

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "PlannerParameters":
        names = {f.name for f in fields(PlannerParameters)}
        for k in d:
            if k not in names:
                raise PlannerParameterError(f"PlannerParameters: unknown field {k!r}; allowed: {', '.join(sorted(names))}")
        return PlannerParameters(**d)
