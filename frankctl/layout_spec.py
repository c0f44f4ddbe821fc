"""The layouts of frankctl's flat arrays and run files, declared once (issue 24).

Each :class:`Layout` is an ordered table of slots (name, width, unit, meaning). From it
``python -m frankctl.layout_spec`` writes

- the index constants into a marked block of the module that owns the array (plain module-level
  ints, ``CG_KP = 0`` ... ``CG_LEN = 41``: numba freezes them into compiled code as constants,
  exactly like the hand-typed offsets they replaced, and linters and IDEs see real names);
- docs/layouts.md (every layout's table) and the column tables of docs/run-format.md.

To add a slot: add a row to its table (appending keeps every other index), run
``python -m frankctl.layout_spec``, use the new constant. tests/test_layouts.py fails while a
generated block or doc is stale, slots overlap or leave gaps, or a slot lacks a unit or meaning.
Column tables (``kind="columns"``: steps.csv) have names only, no offsets: their rows are dicts.

This module imports nothing of frankctl: the tables are data, and the owning modules read none
of it at run time.
"""
from __future__ import annotations

import re
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Slot:
    name: str      # the constant is PREFIX_name (the column's name for a column table)
    unit: str      # SI unit; "-" dimensionless, "code" an enumeration or flag
    meaning: str
    width: int = 1


@dataclass(frozen=True)
class Layout:
    key: str        # the generated block's name in ``module`` and the table's in the docs
    prefix: str     # constants are PREFIX_NAME ("" for a column table)
    module: str     # the file holding the generated block (relative to the repository)
    title: str
    slots: tuple[Slot, ...]
    start: int = 0          # first index: a tail that extends another layout starts at its length
    length_name: str = ""   # default PREFIX_LEN
    names: str = ""         # also emit the slot names as a tuple of this name (a column order)
    sizes: tuple[tuple[str, int, str], ...] = ()  # named sizes emitted before the slots
    kind: str = "array"     # "array": index constants; "columns": the names tuple only

    @property
    def length(self) -> int:
        return self.start + sum(s.width for s in self.slots)

    @property
    def length_const(self) -> str:
        return self.length_name or f"{self.prefix}_LEN"

    def offsets(self) -> list[tuple[Slot, int]]:
        out, i = [], self.start
        for s in self.slots:
            out.append((s, i))
            i += s.width
        return out

    def const(self, slot: Slot) -> str:
        return f"{self.prefix}_{slot.name}"


def table(key: str, prefix: str, module: str, title: str, rows: str, **options) -> Layout:
    """A layout from its table: a row a slot, ``name[:width] | unit | meaning``; a line indented
    deeper than the rows continues the meaning above it."""
    slots: list[list] = []
    for line in textwrap.dedent(rows).strip("\n").splitlines():
        if line[:1].isspace():
            slots[-1][2] += " " + line.strip()
            continue
        name, unit, meaning = (cell.strip() for cell in line.split("|", 2))
        name, _, width = name.partition(":")
        slots.append([name, unit, meaning, int(width or 1)])
    return Layout(key, prefix, module, title, tuple(Slot(*s) for s in slots), **options)


# --- the compiled controller (frankctl/layout.py) ------------------------------------------------

CG = table("cg", "CG", "frankctl/layout.py",
      "controller configuration (constant over a run; build.controller_array)", """
    KP          | 1/s^4   | PFL gain on the leg-length error (control.gains.pfl_gains)
    KD          | 1/s^3   | PFL gain on the leg-speed error
    KDD         | 1/s^2   | PFL gain on the leg-acceleration error
    KDDD        | 1/s     | PFL gain on the leg-jerk error
    VARIANT     | code    | the PFL law: VARIANT_FULL, VARIANT_REDUCED, VARIANT_REDUCED_PRINTED
    UMAX        | A       | current limit of both motors (robot.u_max)
    HIP_KP      | A/rad   | flight hip servo gain
    HIP_KD      | A s/rad | flight hip servo damping
    SEA_KP      | A/m     | flight SEA reset gain
    SEA_KD      | A s/m   | flight SEA reset damping
    LA_FLIGHT   | m       | SEA flight set-point
    THETA0      | rad     | eq. 6's neutral touch-down angle
    K_RAIBERT   | rad s/m | eq. 6's gain on the forward-speed error
    XDOT_R      | m/s     | forward speed reference
    TH_MIN      | rad     | smallest touch-down angle commanded
    TH_MAX      | rad     | largest touch-down angle commanded
    DT          | s       | control period (1/controller.rate_hz)
    T_BLEND     | s       | reference start blend duration (0 = none)
    LA_SPEED    | m/s     | SEA speed the planners use
    ENERGY_MODE | code    | the planner's energy rule: ENERGY_SYMMETRY, ENERGY_MODEL_EXACT, ENERGY_PAPER_EQ7(_PLUS)
    FF          | code    | 1: PFL feed-forward on, 0: off
    LA_MIN      | m       | SEA lower travel limit
    LA_MAX      | m       | SEA upper travel limit
    LA_ACCEL    | m/s^2   | SEA acceleration rounding the profile's corners
    KIND        | code    | the stance controller: KIND_PFL, KIND_BASELINE
    EST_A:5     | -       | estimator alpha per channel (theta, L, La, x, y): alpha at CG_EST_A + c
    EST_B:5     | -       | estimator beta per channel (theta, L, La, x, y): beta at CG_EST_B + c
    TD_RATE     | -       | a touch-down is accepted once the leg compresses at this share of the hip's closing speed
                              (estimator.touchdown_rate)
    TD_MAX      | ticks   | ... or at the latest after this many ticks of contact (estimator.touchdown_max_ticks)
    TO_TOL      | m       | a contact loss with the leg more than this off its stop is a bounce, not a take-off
                              (estimator.takeoff_tol_m)
    FB_RAMP     | s       | stance feedback ramp time (controller.feedback_ramp_s; 0 = full feedback from touch-down)
    SETTLE      | s       | the settled-foot re-plan this long after touch-down, with the foot height measured then
                              (planner.replan_settled_s; 0 = off)
    LAND_DY     | m       | the planned landing's ground height minus the take-off foothold's (the foothold task's
                              sighted planner, experiments/foothold.py; 0 = the same height, the paper's planner)
""")

EST = table("est", "E", "frankctl/layout.py",
      "estimator and controller state (hip position and velocity in flight, joint states in stance)", """
    PHASE         | code  | the estimate's phase: FLIGHT 0, STANCE 1
    T             | s     | time of the last sample
    TH            | rad   | leg angle
    L             | m     | leg length
    LA            | m     | SEA position
    X             | m     | hip x
    Y             | m     | hip y
    THD           | rad/s | leg angular speed
    LD            | m/s   | leg length speed
    LAD           | m/s   | SEA speed
    XD            | m/s   | hip forward speed
    YD            | m/s   | hip vertical speed
    FOOTX         | m     | foot x in stance
    FOOTY         | m     | foot y in stance
    ULEG          | A     | the leg current last commanded
    UHIP          | A     | the hip current last commanded
    TTD           | s     | time of the accepted touch-down
    THTD_CMD      | rad   | touch-down angle commanded for the coming stance
    INIT          | code  | 1 once estimator_init has run
    THRUST_A      | A     | the baseline controller's thrust current
    APEX_T        | s     | time of the estimate's last apex (peak of its parabola)
    APEX_Y        | m     | height of the estimate's last apex
    APEX_XD       | m/s   | forward speed at the estimate's last apex
    TD_N          | ticks | ticks the contact flag has said stance while the estimate is in flight
    LMEAS         | m     | the last L sample
    SETTLED       | code  | the settled-foot re-plan: 0 before it in a stance, 1 when due (the robot returns for it),
                              2 once done
    FOOTY_SETTLED | m     | mean foot height measured over the settled-foot window
    FOOTY_N       | -     | samples in that mean
""")

MEAS = table("meas", "M", "frankctl/layout.py",
      "one sensor sample (SI units after encoder scaling)", """
    T       | s    | sample time
    TH      | rad  | leg angle
    L       | m    | leg length
    LA      | m    | SEA position
    X       | m    | hip x
    Y       | m    | hip y
    CONTACT | code | the contact switch's reported flag (1 in contact)
""")

COUT = table("cout", "C", "frankctl/layout.py",
      "the controller's outputs and diagnostics for one tick", """
    ULEG    | A     | leg (SEA) motor current
    UHIP    | A     | hip motor current
    LREF    | m     | stance leg-length reference (NaN in flight)
    LDREF   | m/s   | its first derivative
    LDDREF  | m/s^2 | its second derivative
    LDDDREF | m/s^3 | its third derivative
    LAREF   | m     | the planned actuator profile L_lin(t)
    LDD     | m/s^2 | model-evaluated L'' on the estimated state
    LDDD    | m/s^3 | model-evaluated L''' on the estimated state
    SAT     | code  | 1 when the leg current was clipped at u_max
""")

# --- the robot's parameter vector (frankctl/params.py) -------------------------------------------

P = table("p", "P", "frankctl/params.py",
      "robot parameters as compiled code sees them (RobotParams.to_array); M_h and W_h are derived (boom "
      "on/off) so the equations never branch on the boom flag", """
    L0           | m         | natural leg length (hard stop)
    m_s          | kg        | sprung (body) mass
    m_l          | kg        | unsprung (leg) mass
    m_e          | kg        | effective reflected actuator mass
    J_l          | kg m^2    | leg inertia about its own centre of mass
    k            | N/m       | main spring constant
    c_main       | m         | main spring preload
    k_p          | N/m       | tension spring constant
    c_tension    | m         | tension spring preload
    K_t          | N m/A     | motor torque constant
    N            | -         | hip motor gear ratio
    gamma        | N/A       | SEA actuator constant
    b1           | N s/m     | SEA viscous friction
    f1           | N         | SEA Coulomb friction
    b2           | N s/m     | leg viscous friction
    f2           | N         | leg Coulomb friction
    b3           | N m s/rad | hip viscous friction
    L_B          | m         | boom length
    m_B          | kg        | boom mass
    u_max        | A         | current limit, both motors
    g            | m/s^2     | gravity
    d_l          | m         | leg centre of mass from the foot (RobotParams.d_l_value)
    mu           | m/s       | Coulomb friction smoothing s(v) = (2/pi) atan(v/mu)
    M_h          | kg        | effective mass at the hip (derived: body plus a third of the boom)
    W_h          | N         | effective weight at the hip (derived: body plus half the boom's weight)
    La_min       | m         | SEA lower travel limit
    La_max       | m         | SEA upper travel limit
    La_speed_max | m/s       | SEA maximum speed used by the planners
    y_pivot      | m         | height of the boom's pitch axis above the floor
    boom_geo     | code      | boom_model: 1 geometric, 0 effective (derived)
""", length_name="N_PARAMS", names="P_NAMES")

# --- the plant (frankctl/sim/plant.py) -----------------------------------------------------------

PS = table("ps", "PS", "frankctl/sim/plant.py",
      "plant state", """
    PHASE    | code  | FLIGHT 0, STANCE 1
    T        | s     | plant time
    FOOTX    | m     | foot x in stance
    FOOTY    | m     | foot y in stance
    GROUND   | m     | ground height under the foot's next (or current) contact
    RING     | -     | samples written into the sensor delay ring
    NEG_GRF  | ticks | consecutive stance ticks with a negative normal force
    PHASE_T0 | s     | time the current phase began
    XS:6     | SI    | 6 stance states: theta, L, La, thetad, Ld, Lad
    XF:8     | SI    | 8 flight states: x, y, theta, La, xd, yd, thetad, Lad
""")

SC = table("sc", "SC", "frankctl/sim/plant.py",
      "sensor configuration: per channel (theta, L, La, x, y, contact) noise std, resolution, delay; then "
      "the contact switch's debounce", """
    NOISE:6  | SI    | noise standard deviation of channel c at SC_NOISE + c
    RES:6    | SI    | quantisation step of channel c at SC_RES + c (0 = none)
    DELAY:6  | ticks | delay of channel c at SC_DELAY + c
    DEBOUNCE | ticks | the contact switch's debounce
""", sizes=(("N_CH", 6, "sensor channels"),))

SG = table("sg", "SG", "frankctl/sim/plant.py",
      "simulation settings (a terrain, terrain.segments_array's form, follows them when sg is longer: "
      "SG_TERRAIN)", """
    DT         | s   | control period
    SUBSTEPS   | -   | RK4 substeps per control tick
    Y_MIN      | m   | a hip lower than this above the ground is a fall
    TH_MAX     | rad | a leg angle beyond this is a fall
    STANCE_MAX | s   | a stance longer than this is a fall
    FLIGHT_MAX | s   | a flight longer than this is a fall
    GROUND_MU  | -   | ground friction coefficient of the slip flag
""")

HS = table("hs", "HS", "frankctl/sim/plant.py",
      "per-hop record (filled as the hop goes; steps.csv's row is made from it)", """
    T_TD     | s     | touch-down time
    THETA_TD | rad   | leg angle at touch-down
    FOOT_X   | m     | foot x at touch-down
    GROUND_Y | m     | ground height under the foot
    T_TO     | s     | take-off time (NaN before it)
    LD_TO    | m/s   | leg speed just before the take-off impact
    THETA_TO | rad   | leg angle at take-off
    T_APEX   | s     | apex time
    Y_APEX   | m     | apex height
    XD_APEX  | m/s   | forward speed at apex
    U_PEAK   | A     | peak |u_leg| in stance
    N_STANCE | ticks | stance ticks
    N_SAT    | ticks | stance ticks with the leg current saturated
    ERR2     | m^2   | sum over stance ticks of (L - L_ref)^2
    GRF_MIN  | N     | minimum normal ground force in stance
    SLIP     | code  | 1 once the friction cone was left (or the normal force < 0)
    FALL     | code  | why the hop fell (FALL_*; 0 none)
""")

TRACE = table("trace", "TR", "frankctl/sim/plant.py",
      "trace.csv's row, one a control tick (filled by plant.trace_row; docs/run-format.md)", """
    t         | s     | time of the tick
    step      | -     | hop index
    phase     | code  | 0 flight, 1 stance
    x         | m     | hip x (plant truth)
    y         | m     | hip y
    theta     | rad   | leg angle
    L         | m     | leg length (L0 in flight)
    La        | m     | SEA position
    xd        | m/s   | hip forward speed
    yd        | m/s   | hip vertical speed
    thetad    | rad/s | leg angular speed
    Ld        | m/s   | leg length speed
    Lad       | m/s   | SEA speed
    u_leg     | A     | leg current applied over the following tick
    u_hip     | A     | hip current applied over the following tick
    L_ref     | m     | stance reference (NaN in flight)
    Ld_ref    | m/s   | its first derivative
    Ldd_ref   | m/s^2 | its second derivative
    Lddd_ref  | m/s^3 | its third derivative
    La_ref    | m     | the planned actuator profile L_lin(t)
    Ldd       | m/s^2 | the controller's model-evaluated L'' on its estimated state
    Lddd      | m/s^3 | the controller's model-evaluated L''' on its estimated state
    grf_n     | N     | normal ground force (0 in flight)
    grf_t     | N     | tangential ground force (0 in flight)
    m_theta   | rad   | the leg-angle sample the controller used (noise, quantisation, delay applied)
    m_L       | m     | the leg-length sample
    m_La      | m     | the SEA sample
    m_x       | m     | the hip-x sample
    m_y       | m     | the hip-y sample
    m_contact | code  | the contact flag the controller used (1 in contact)
""", length_name="N_TRACE", names="TRACE_COLUMNS")

# --- the compliant plant (frankctl/sim/compliant.py) ---------------------------------------------

CS = table("cs", "CS", "frankctl/sim/compliant.py",
      "compliant plant state", """
    T       | s    | plant time
    LOCKED  | code | 1 with the leg on its stop, 0 free
    ANCHOR  | m    | the tangential spring's anchor x
    TOUCH   | code | 1 once the anchor is set
    FN      | N    | the last normal ground force
    FT      | N    | the last tangential ground force
    SLIDE   | m    | path the foot slid
    LD_STOP | m/s  | the leg's speed when it last reached its stop
    X:10    | SI   | 10 states: x, y, theta, L, La, xd, yd, thetad, Ld, Lad
""")

GP = table("gp", "GP", "frankctl/sim/compliant.py",
      "ground parameters", """
    K  | N/m   | ground stiffness
    B  | N s/m | ground damping
    MU | -     | friction coefficient
    Y  | m     | ground height
""")

# --- stance references (frankctl/control/reference.py) -------------------------------------------

SEG_W, MAX_SEG = 6, 8
R = table("ref", "R", "frankctl/control/reference.py",
      "a stance leg-length reference (control/reference.py)", f"""
    OMEGA                  | rad/s | w = sqrt(k/M_h)
    C                      | m     | C = L0 + c_main - W_h/k
    NSEG                   | -     | segments in use
    TBLEND                 | s     | blend duration T
    SEG0:{SEG_W * MAX_SEG} | SI    | MAX_SEG segments of SEG_W: tau_start [s], La0, La1, La2, A, B [m]
    BLEND:8                | m     | 8 blend polynomial coefficients in s = tau/T
    TAU_TO                 | s     | planned take-off time since touch-down
    LD_TO                  | m/s   | planned take-off leg speed
""", sizes=(("SEG_W", SEG_W, "values per segment"), ("MAX_SEG", MAX_SEG, "segments: two rounded moves of 4")))

R_PENDING = table("ref_pending", "R", "frankctl/control/reference.py",
      "the pending plan behind the active reference (new_ref(pending=True); planner.replan_delay_ticks)", f"""
    PEND_FLAG        | code | 1 while a plan is pending
    PEND_TAU         | s    | tau at which it takes over
    PEND0:{R.length} | SI   | the pending plan (the reference's layout)
""", start=R.length, length_name="R_LEN_PENDING")

# --- the planners' scratch (frankctl/planning/slip.py, reachable.py) -----------------------------

MAX_NODES = 8
WK = table("wk", "WK", "frankctl/planning/slip.py",
      "float scratch of one evaluation thread", f"""
    ROT:{2 * MAX_NODES} | -  | node rotations (2 per Gauss-Legendre node, MAX_NODES nodes)
    USER:16             | SI | room for the caller's states
""")

PF = table("pf", "PF", "frankctl/planning/slip.py",
      "a stance prefix (slip_prefix): the stance up to the end of the first move, shared by every thrust of "
      "one L_a0", f"""
    NSEG           | -     | segments of the first move before its final hold (the thrust starts on that hold)
    T              | s     | start of that hold: the prefix's end
    TH             | rad   | theta at PF_T
    THD            | rad/s | thetad at PF_T
    TAU            | s     | take-off within the prefix (NaN: none)
    FA             | m     | L - L0 at PF_T, where the take-off scan goes on
    TEND1          | s     | end of the first move
    FULL           | s     | start of the first segment with no room (inf: none)
    TAU_MAX        | s     | take-off search limit the prefix was scanned for
    REF:{R.length} | SI    | the first move's reference (the ref layout)
""")

HOLD = table("hold", "HOLD", "frankctl/planning/slip.py",
      "the stance at the end of the first move's hold, where a thrust starting at t_s takes over "
      "(slip_stance_prefixed; one per sigma pair)", """
    TS  | s     | the thrust's start it holds for (NaN: nothing held)
    TAU | s     | take-off by then (NaN: none)
    FA  | m     | L - L0 at HOLD_TS for the take-off scan
    TH  | rad   | theta at HOLD_TS
    THD | rad/s | thetad at HOLD_TS
""")

RG = table("rg", "RG", "frankctl/planning/reachable.py",
      "a row of a reachable-grid evaluation (SI units, radians)", """
    LA0      | m     | the policy's actuator hold L_a0
    SIGMA    | -     | thrust: -1 down ... 0 none ... 1 up
    TS       | s     | thrust start
    LA_LIMIT | m     | the travel limit the thrust heads for
    TAU_TO   | s     | take-off time since touch-down
    TH_TO    | rad   | leg angle at take-off
    THD_TO   | rad/s | leg angular speed at take-off
    LD_TO    | m/s   | leg speed at take-off
    XD_TO    | m/s   | hip forward speed after take-off
    TH_NEXT  | rad   | the next touch-down angle
    T_FLIGHT | s     | flight time to the next touch-down
    X_FOOT   | m     | the next foothold's x
    S        | m     | step length
    Y_APEX   | m     | apex height of the flight
    XD_APEX  | m/s   | forward speed at that apex
    OK       | code  | > 0 valid; otherwise why not (PT_*)
""")

# --- steps.csv (frankctl/experiments/loop.py): dict rows, filled by name -------------------------

STEPS = table("steps", "", "frankctl/experiments/loop.py",
      "steps.csv, every run (one row per hop i: flight i-1 → touch-down i → stance i → take-off i → apex i)", """
    step                  | –   | hop index, from 0 (figures, captions and `report --hops` count hops from 1: hop =
                                    step + 1)
    h_cmd                 | m   | commanded apex height (hip, world y) after stance i
    h_apex                | m   | achieved apex height after stance i
    apex_error_pct        | %   | 100·|h_apex − h_cmd| / (h_cmd − L0 − ground_y): of the commanded apex *clearance*
                                    (the headline)
    apex_error_height_pct | %   | 100·|h_apex − h_cmd| / (h_cmd − ground_y): of the commanded apex *height*, the other
                                    reading of Fig. 5's caption (docs/paper.md)
    theta_td_cmd          | rad | touch-down angle commanded (by the model law or eq. 6, `touchdown.kind`)
    theta_td              | rad | actual leg angle at touch-down i
    theta_to              | rad | leg angle at take-off i
    xdot_cmd              | m/s | commanded apex forward speed (`commands.xdot`, else `touchdown.xdot_r`)
    xdot_apex             | m/s | forward hip speed at apex i
    xdot_error_pct        | %   | 100·(xdot_apex − xdot_cmd)/xdot_cmd (signed)
    h_plan                | m   | apex height the planner aimed at (h_cmd plus the adaptation's correction; the final
                                    target of the touch-down re-plan)
    xdot_plan             | m/s | apex speed the touch-down law aimed at (xdot_cmd plus the correction)
    xdot_pred             | m/s | apex speed the model law predicted for its θ_TD (NaN with eq. 6)
    clamped               | 0/1 | the command was out of reach: the planner aimed at the nearest reachable hop instead
                                    (apex: `plan_status` 1; step length: infeasible)
    foot_x                | m   | foot position at touch-down i
    ground_y              | m   | ground height under foot i (plant truth; the controller is not told)
    step_length           | m   | foot_x[i] − foot_x[i−1] (NaN for step 0)
    ld_to_des             | m/s | take-off leg speed L̇ the planner asked for
    ld_to_actual          | m/s | L̇ just before the take-off impact
    u_peak                | A   | peak |u_leg| during stance i
    sat_share             | –   | share of stance ticks with |u_leg| at u_max
    L_rms_mm              | mm  | RMS of L − L_ref over stance i (plant truth)
    grf_min               | N   | minimum normal ground force in stance i
    slip                  | 0/1 | tangential/normal force ratio exceeded `ground_mu` (or normal < 0) in stance i
    t_td                  | s   | event times
    t_to                  | s   | event times
    t_apex                | s   | event times
    plan_status           | –   | 0 ok; 1 the command needed more thrust than the SEA limits allow (plan clamped); 2
                                    the plan found no take-off; 3 the flight prediction found no touch-down
    plan_ms               | ms  | wall time of the plan made at take-off i−1 (during flight)
    replan_ms             | ms  | wall time of the re-plan at the measured touch-down
""", names="STEP_COLUMNS", kind="columns")

STEPS_STEP_LENGTH = table("steps_step_length", "", "frankctl/experiments/loop.py",
      "steps.csv of step-length and foothold runs, added: the step into foothold i (planned by stance i−1)", """
    step_length_cmd   | m   | commanded S_ref for this step
    step_length_plan  | m   | step length the planner aimed at (S_ref plus the adaptation's correction)
    step_length_pred  | m   | what the planner's closed form predicted for its final plan
    step_length_error | m   | achieved − commanded (signed)
    feasible          | 0/1 | the command was inside the reachable set (prediction within 0.1 mm)
    infeasible_dist   | m   | for infeasible commands, the distance to the nearest reachable step taken instead
    grid_ms           | ms  | reachable-grid and Nelder–Mead refinement wall times of the take-off plan
    refine_ms         | ms  | reachable-grid and Nelder–Mead refinement wall times of the take-off plan
""", names="STEP_LENGTH_COLUMNS", kind="columns")

STEPS_FOOTHOLD = table("steps_foothold", "", "frankctl/experiments/loop.py",
      "steps.csv of foothold runs (experiments/foothold.py, docs/terrain.md), added", """
    foothold_x     | m   | the target of this foothold
    foothold_error | m   | the foot's miss
    on_stone       | 0/1 | the foot is on the target's stone
""", names="FOOTHOLD_COLUMNS", kind="columns")

STEPS_CONTACT = table("steps_contact", "", "frankctl/experiments/loop.py",
      "steps.csv of MuJoCo and compliant-ground runs, added: what frankctl's pinned foot cannot measure "
      "(docs/mujoco.md)", """
    foot_slide_mm  | mm | path length the foot's contact point slid over the stance
    penetration_mm | mm | the deepest the foot went into the ground
""", names="MUJOCO_STEP_COLUMNS", kind="columns")

LAYOUTS: tuple[Layout, ...] = (CG, EST, MEAS, COUT, P, PS, SC, SG, HS, TRACE, CS, GP, R, R_PENDING, WK, PF, HOLD,
                               RG, STEPS, STEPS_STEP_LENGTH, STEPS_FOOTHOLD, STEPS_CONTACT)

# docs/run-format.md's generated tables: block name -> layout
RUN_FORMAT_BLOCKS = {"steps": STEPS, "steps_step_length": STEPS_STEP_LENGTH, "trace": TRACE}

HEADER = "GENERATED by frankctl/layout_spec.py from its tables: edit them, then `python -m frankctl.layout_spec`"
_BEGIN = "# <layout {key}>"
_END = "# </layout {key}>"
_MD_BEGIN = "<!-- <layout {key}>"
_MD_END = "<!-- </layout {key}> -->"


def _comment(slot: Slot) -> str:
    width = f", {slot.width} slots" if slot.width > 1 else ""
    return f"[{slot.unit}{width}] {slot.meaning}"


def block_source(lay: Layout) -> str:
    """The generated block of one layout: its constants, one line each, the meaning beside it."""
    lines = []
    for name, value, meaning in lay.sizes:
        lines.append(f"{name} = {value}  # {meaning}")
    if lay.kind == "array":
        for slot, i in lay.offsets():
            code = f"{lay.const(slot)} = {i}"
            comment = _comment(slot)
            if len(code) + 4 + len(comment) <= 116:
                lines.append(f"{code}  # {comment}")
            else:
                lines += [f"# {c}" for c in textwrap.wrap(comment, 114)] + [code]
        lines.append(f"{lay.length_const} = {lay.length}")
    if lay.names:
        names = ", ".join(f'"{s.name}"' for s in lay.slots)
        wrapped = textwrap.wrap(names, 116 - 4, break_long_words=False, break_on_hyphens=False)
        lines.append(f"{lay.names} = (")
        lines += [f"    {w}" for w in wrapped]
        lines[-1] += ","
        lines.append(")")
    return "\n".join([f"{_BEGIN.format(key=lay.key)} {HEADER}", *lines, _END.format(key=lay.key)]) + "\n"


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def table_md(lay: Layout, indices: bool) -> str:
    """A markdown table of the layout; consecutive slots of one unit and meaning share a row."""
    head = "| slot | index | width | unit | meaning |\n|---|---|---|---|---|" if indices else \
        "| column | unit | meaning |\n|---|---|---|"
    rows: list[list] = []
    for slot, i in lay.offsets():
        name = f"`{lay.const(slot) if lay.kind == 'array' and indices else slot.name}`"
        if not indices and rows and rows[-1][2:] == [slot.unit, slot.meaning]:
            rows[-1][0] += f", {name}"
            continue
        rows.append([name, i, slot.unit, slot.meaning] if not indices else [name, i, slot.width, slot.unit,
                                                                             slot.meaning])
    lines = [head]
    for r in rows:
        cells = [r[0]] + ([] if not indices else [str(r[1]), str(r[2])]) + [_md_cell(str(c)) for c in r[-2:]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_format_block(key: str) -> str:
    lay = RUN_FORMAT_BLOCKS[key]
    if lay is TRACE:
        names = ", ".join(s.name for s in TRACE.slots)
        body = "`" + "\n".join(textwrap.wrap(names, 96, break_long_words=False)) + "`"
    else:
        body = table_md(lay, indices=False)
    return f"{_MD_BEGIN.format(key=key)} {HEADER} -->\n{body}\n{_MD_END.format(key=key)}"


def layouts_md() -> str:
    """docs/layouts.md: every layout's table."""
    out = ["# Array and column layouts", "",
           f"<!-- {HEADER} -->", "",
           "The flat float64 arrays of the compiled core and the columns of the run files, as declared in",
           "`frankctl/layout_spec.py`. Each table's constants live in a generated block of the module",
           "named (plain ints, frozen into compiled code as constants); `tests/test_layouts.py` checks",
           "that the blocks and this page are current, that slots are disjoint and contiguous and that",
           "every slot has a unit and a meaning. To add a slot: append a row to its table in",
           "`frankctl/layout_spec.py`, run `python -m frankctl.layout_spec`, use the new constant.", ""]
    for lay in LAYOUTS:
        where = f"`{lay.module}`"
        out.append(f"## `{lay.key}`: {lay.title}")
        out.append("")
        if lay.kind == "array":
            extends = f", from index {lay.start}" if lay.start else ""
            out.append(f"Constants `{lay.prefix}_*` in {where}; length `{lay.length_const}` = {lay.length}{extends}.")
        else:
            out.append(f"Column names in {where} (`{lay.names}`); rows are filled by name.")
        if lay.sizes:
            out.append("Sizes: " + ", ".join(f"`{n}` = {v} ({m})" for n, v, m in lay.sizes) + ".")
        out.append("")
        out.append(table_md(lay, indices=lay.kind == "array"))
        out.append("")
    return "\n".join(out)


def _replace_block(text: str, begin: str, end: str, new: str, where: str) -> str:
    # the begin marker's line, whatever follows it on that line, up to the end marker's
    pattern = re.compile(re.escape(begin) + r"[^\n]*\n.*?" + re.escape(end) + r"\n?", re.S)
    if len(pattern.findall(text)) != 1:
        raise ValueError(f"{where}: expected one generated block {begin!r}")
    return pattern.sub(lambda _: new, text, count=1)


def generated_files() -> dict[Path, str]:
    """Every file this module writes, as it should read now (paths absolute)."""
    out: dict[Path, str] = {}

    def current(path: Path) -> str:
        return out.get(path) or path.read_text()

    for lay in LAYOUTS:
        path = ROOT / lay.module
        out[path] = _replace_block(current(path), _BEGIN.format(key=lay.key), _END.format(key=lay.key),
                                   block_source(lay), lay.module)
    path = ROOT / "docs" / "run-format.md"
    for key in RUN_FORMAT_BLOCKS:
        out[path] = _replace_block(current(path), _MD_BEGIN.format(key=key), _MD_END.format(key=key),
                                   run_format_block(key) + "\n", "docs/run-format.md")
    out[ROOT / "docs" / "layouts.md"] = layouts_md()
    return out


def main() -> None:
    files = generated_files()
    changed = [p for p, text in files.items() if not p.exists() or p.read_text() != text]
    for path in changed:
        path.write_text(files[path])
    print("\n".join(str(p.relative_to(ROOT)) for p in changed) or "layouts: up to date", file=sys.stderr)


if __name__ == "__main__":
    main()
