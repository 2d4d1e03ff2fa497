"""The cascaded NDI/INDI controller: one step from IMU + estimate + reference to the actuator
channels (design.md §4; paper §4).

Per step (order matters; the INDI increments need the actuators' state *now*)::

    1. actuator model ← the command sent last step        → [L M N X Z]_model, Y_model
       (NI_ACT_FB = 1: ← the measured actuator state; NI_ACT_ID: its time constants identified
       from the measurements, design.md §4.2)
    2. one LowPass2 on 12 channels: gyro − b_g (3), accel − b_a (3), [L M N X Z]_model (5), sin φ
       → Ω̇_0 = d/dt gyro_f, f_B,f, τ_0, û_0 (same filter, same delay; Smeur et al. 2016)
    3. x, z:  PID → x̂̈_des → position INDI (Eq. 27) → X, Z
    4. y:     reference model + PD − v_ad (sigma-pi) → NDI or INDI → φ_d
       (NI_POS_FRAME = 1: the x and y pseudo-controls are rotated into the heading frame first
       and 3-4 invert there; regular at ψ = ±90°, where the paper's decomposition is singular)
    5. φ_d, θ_d, ψ_d: cascade PD → Ω̇_des → attitude INDI (Eq. 20) → L, M, N
    6. allocation [L M N X Z] → U → channels (saturation: attitude first)

The outer loops read the estimate (``nav``: position, velocity, Euler angles); the INDI
loops read the raw IMU sample themselves (bias-corrected with ``nav``'s bias estimates) and
filter it. The rate feedback of the attitude cascade is the bias-corrected raw gyro.
The roll reference has no feed-forward: φ̇_d = φ̈_d = 0. θ_d is capped to
min(NI_THETA_MAX, tilt_max) (holding θ needs a tilt of about −θ); its derivatives are zeroed
while the cap is active.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.actuator_id import ActuatorIdentifier
from autopilot.control.actuator_model import ActuatorModel
from autopilot.control.allocation import AllocationLimits, Allocator
from autopilot.control.attitude_indi import AttitudeGains, AttitudeIndi
from autopilot.control.filters import LowPass2
from autopilot.control.lateral_ndi import LAW_INDI, LateralGains, LateralNdi
from autopilot.control.position_indi import PositionGains, PositionIndi
from autopilot.control.sigma_pi import NetworkParams, SigmaPiNetwork
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorCommand, ActuatorState, NavState, Reference
from autopilot.model.frames import R_from_euler
from autopilot.params.store import ParamStore

__all__ = ["ControlGains", "ControlOutput", "CascadeController"]


#: sign of the pitch step that gives the body X a stuck tilt cannot (design.md §5.4): fixed by
#: the frames (a positive θ pitches the thrust toward +x), so a constant, not a parameter
X_PITCH_SIGN = 1.0


@dataclass(frozen=True, slots=True)
class ControlGains:
    """Every controller tunable, in SI units (rad), grouped by loop.

    filter_hz : INDI low-pass cut-off [Hz]; filter_sync : pair the differentiated gyro with
    the mean of the last two filtered model outputs (True) or with the latest one (False).
    theta_max : cap on |θ_d| [rad].
    heading_frame : invert x/y in the heading frame (regular at ψ = ±90°) instead of the
    paper's world-frame decomposition.
    act_feedback : INDI's actuator state from the measured rotor speeds and tilts when a fresh
    measurement is given (True), or from the first-order model of the commands (False, the
    paper's form; design.md §4.2).
    act_id : identify the motor and servo time constants from the measured actuator state and
    let the actuator model take an identified one that differs from the model's by more than
    ``act_id_tol`` (relative) (design.md §4.2).
    act_fb_timeout_s : largest age of an actuator measurement the core passes on [s].
    """

    attitude: AttitudeGains
    position: PositionGains
    lateral: LateralGains
    network: NetworkParams
    allocation: AllocationLimits
    filter_hz: float
    filter_sync: bool
    theta_max: float
    heading_frame: bool = False
    act_feedback: bool = False
    act_id: bool = False
    act_id_tol: float = 0.25
    act_fb_timeout_s: float = 0.005

    @classmethod
    def from_params(cls, store) -> ControlGains:
        """Map the NI_* parameters of ``params/schema/control.yaml`` (a ParamStore, or any
        mapping name → value) to gains: the one place where deg → rad and int → bool happen."""
        p = store.__getitem__
        rad = math.radians
        law = int(p("NI_LAT_LAW"))
        # the paper's NDI law flies Table 2's y row; the INDI law its own, stiffer pair
        ndi_y, indi_y = (p("NI_LAT_Y_P"), p("NI_LAT_Y_D")), (p("NI_LAT_INDI_P"), p("NI_LAT_INDI_D"))
        k_y = indi_y if law == LAW_INDI else ndi_y
        return cls(
            attitude=AttitudeGains(kp=(p("NI_ATT_R_P"), p("NI_ATT_P_P"), p("NI_ATT_Y_P")),
                                   kd=(p("NI_ATT_R_D"), p("NI_ATT_P_D"), p("NI_ATT_Y_D"))),
            position=PositionGains(kp_x=p("NI_POS_X_P"), ki_x=p("NI_POS_X_I"), kd_x=p("NI_POS_X_D"),
                                   kp_z=p("NI_POS_Z_P"), ki_z=p("NI_POS_Z_I"), kd_z=p("NI_POS_Z_D"),
                                   i_limit=p("NI_POS_I_LIM"), g_damp=p("NI_POS_G_DAMP")),
            lateral=LateralGains(k_p=k_y[0], k_d=k_y[1], law=law,
                                 rm_omega=p("NI_LAT_RM_W"), rm_zeta=p("NI_LAT_RM_Z"),
                                 phi_max=rad(p("NI_PHI_MAX")), use_side_force=bool(p("NI_LAT_YMODEL"))),
            network=NetworkParams(enabled=bool(p("NI_NN_EN")), gamma=p("NI_NN_GAMMA"), e0=p("NI_NN_E0"),
                                  kappa=p("NI_NN_KAPPA"), w_max=p("NI_NN_WMAX"), v_max=p("NI_NN_VMAX"),
                                  bias=bool(p("NI_NN_BIAS")), normalise=bool(p("NI_NN_NORM"))),
            allocation=AllocationLimits(omega_min_frac=p("NI_AL_WMIN"), w_att=p("NI_AL_W_ATT"),
                                        tail_reversible=bool(p("NI_AL_TAIL_REV")),
                                        mode=int(p("NI_ALLOC_MODE")),
                                        gov_frac=p("NI_VPP_GOV"), gov_frac_tail=p("NI_VPP_GOV_T"),
                                        tail_min_frac=p("NI_VPP_TMIN"), w_x_tilt=p("NI_AL_W_XTILT")),
            filter_hz=p("NI_FILT_HZ"),
            filter_sync=bool(p("NI_FILT_SYNC")),
            theta_max=rad(p("NI_THETA_MAX")),
            heading_frame=bool(p("NI_POS_FRAME")),
            act_feedback=bool(p("NI_ACT_FB")),
            act_id=bool(p("NI_ACT_ID")),
            act_id_tol=p("NI_ACT_ID_TOL"),
            act_fb_timeout_s=p("NI_ACT_FB_TMO"),
        )

    @classmethod
    def defaults(cls) -> ControlGains:
        """The schema defaults (paper Table 2, design.md §4.5)."""
        return cls.from_params(ParamStore.load(values_path=None, persist=False))


@dataclass(slots=True)
class ControlOutput:
    """One controller step.

    cmd : (w1, tail, w3, a1, a3, b1, b2, b3), the normalised channels of design.md §6.1.
    U : (5,) allocated U.  demand : (5,) demanded [L M N X Z] [N·m, N].
    achieved : (5,) K U, what the allocation makes.
    phi_d, theta_d : attitude commands [rad] (theta_d after the cap).
    v_ad : network output [m/s²].  accel_des : (ẍ_des, v, z̈_des) [m/s²] (v: lateral pseudo-control).
    delta_tau : τ_cmd − τ_0 [N·m]; delta_force : (X − X_0, Z − Z_0) [N] (the INDI increments).
    omega_dot_des, omega_dot_0 : desired and measured (filtered) angular acceleration [rad/s²].
    saturated : the allocation hit a limit.  valid : False if a non-finite value appeared
    (the previous command is then held).
    act_measured : the INDI actuator state of this step is the measured one (False: the model's,
    by choice or because no fresh measurement was given).
    """

    cmd: tuple[float, float, float, float, float, float, float, float]
    U: np.ndarray
    demand: np.ndarray
    achieved: np.ndarray
    phi_d: float
    theta_d: float
    v_ad: float
    accel_des: tuple[float, float, float]
    delta_tau: tuple[float, float, float]
    delta_force: tuple[float, float]
    omega_dot_des: tuple[float, float, float]
    omega_dot_0: tuple[float, float, float]
    saturated: bool
    valid: bool = True
    act_measured: bool = False

    def actuator_command(self, time_us: int, armed: bool) -> ActuatorCommand:
        """The HIL_ACTUATOR_CONTROLS payload for this output."""
        w1, s, w3, a1, a3, b1, b2, b3 = self.cmd
        return ActuatorCommand(time_us=time_us, w1=w1, tail=s, w3=w3, a1=a1, a3=a3, armed=armed, b1=b1, b2=b2,
                               b3=b3)


class CascadeController:
    """The whole controller (design.md §4) at one fixed step.

    Parameters
    ----------
    airframe : Airframe
    gains : ControlGains
    dt_s : float
        Loop period [s] (0.01 at the default 100 Hz).
    """

    def __init__(self, airframe: Airframe, gains: ControlGains, dt_s: float):
        self.af = airframe
        self.gains = gains
        self.dt_s = float(dt_s)
        self.filter = LowPass2(gains.filter_hz, self.dt_s, 12)
        self.actuators = ActuatorModel(airframe, self.dt_s)
        self.identifier = ActuatorIdentifier(self.dt_s, airframe.servo_rate_max)
        self.allocator = Allocator(airframe, gains.allocation)
        #: failed actuators flown around, index -> kind (fail_actuator, design.md §5.4)
        self.failed_actuators: dict[int, str] = {}
        #: tilts found slow (indices 3, 4): flown with their lag taken out of their command by the
        #: flight core, so the pooled servo identification, which has them in it, is no longer taken
        self.slow_tilts: set[int] = set()
        self.attitude = AttitudeIndi(airframe.inertia, gains.attitude)
        self.position = PositionIndi(airframe.mass, gains.position, self.dt_s)
        self.network = SigmaPiNetwork(gains.network, gains.lateral.k_p, gains.lateral.k_d)
        self.lateral = LateralNdi(airframe.mass, gains.lateral, self.network, self.dt_s)
        self._g = airframe.gravity
        self._inv_dt = 1.0 / self.dt_s  # the filter's derivative factor (LowPass2: 1 / dt)
        self._theta_cap = min(gains.theta_max, airframe.tilt_max)
        self.reset_to_hover()

    def set_gains(self, gains: ControlGains) -> None:
        """Apply new gains in flight, keeping the dynamic state (PX4 ``parameters_updated``).

        Kept: the actuator model, the integrators, the lateral reference model, the network
        weights (zeroed only if their number changes, i.e. NI_NN_BIAS toggled), the saturation
        flag. A new filter cut-off rebuilds the filter in steady state at its present output
        (for one step the differentiated gyro reads zero).
        """
        old = self.gains
        self.gains = gains
        if gains.filter_hz != old.filter_hz:
            y = self.filter.output.copy()
            self.filter = LowPass2(gains.filter_hz, self.dt_s, 12)
            self.filter.reset(y)
        if gains.allocation != old.allocation:
            self.allocator = Allocator(self.af, gains.allocation)
        self.attitude = AttitudeIndi(self.af.inertia, gains.attitude)
        i_x, i_z = self.position.i_x, self.position.i_z
        self.position = PositionIndi(self.af.mass, gains.position, self.dt_s)
        lim = gains.position.i_limit
        self.position.i_x, self.position.i_z = max(-lim, min(lim, i_x)), max(-lim, min(lim, i_z))
        W = self.network.W
        self.network = SigmaPiNetwork(gains.network, gains.lateral.k_p, gains.lateral.k_d)
        if W.shape == self.network.W.shape:
            self.network.W = W
        rm = (self.lateral.y_rm, self.lateral.vy_rm, self.lateral.ay_rm)
        self.lateral = LateralNdi(self.af.mass, gains.lateral, self.network, self.dt_s)
        self.lateral.y_rm, self.lateral.vy_rm, self.lateral.ay_rm = rm
        self._theta_cap = min(gains.theta_max, self.af.tilt_max)

    # --- initialisation ---------------------------------------------------------------------
    def reset_to_hover(self) -> None:
        """Reset at rest, level, at the controller model's hover trim (origin, zero biases)."""
        z3 = np.zeros(3)
        nav = NavState(time_us=0, pos_W=z3, vel_W=z3, q_WB=np.array([1.0, 0, 0, 0]), euler=(0.0, 0.0, 0.0),
                       omega_B=z3, accel_W=z3, gyro_bias=z3, accel_bias=z3)
        res = self.allocator.allocate(np.array([0.0, 0.0, 0.0, 0.0, self.af.mass * self._g]))
        self.reset(nav, ActuatorState(res.omega1, res.omega2, res.omega3, res.alpha1, res.alpha3, res.dbeta1,
                                      res.dbeta2, res.dbeta3))

    def reset(self, nav: NavState, actuator_state: ActuatorState, ref: Reference | None = None) -> None:
        """Initialise every state to a steady state: actuator model at ``actuator_state`` (and
        commanded to stay there), filters at the corresponding outputs and at the estimate's
        rates and specific force, integrators and weights zeroed, the lateral reference model
        at the estimate (or at ``ref`` when given)."""
        self.actuators.reset(actuator_state)
        self.identifier.break_chain()
        s = actuator_state
        self._act_cmd = (s.omega1, s.omega2, s.omega3, s.alpha1, s.alpha3, s.dbeta1, s.dbeta2, s.dbeta3)
        phi, theta, psi = nav.euler
        R = R_from_euler(phi, theta, psi)
        a_W = np.asarray(nav.accel_W, dtype=float) + np.array([0.0, 0.0, self._g])
        f_B = R.T @ a_W
        x0 = np.concatenate([np.asarray(nav.omega_B, dtype=float), f_B, self.actuators.v, [math.sin(phi)]])
        self.filter.reset(x0)
        self.position.reset()
        self.network.reset()
        if ref is not None:
            self.lateral.reset(float(ref.pos_W[1]), float(ref.vel_W[1]))
        else:
            self.lateral.reset(float(nav.pos_W[1]), float(nav.vel_W[1]))
        self._saturated = False
        self._x_short = 0.0   # body X the allocation could not give, over Z (a stuck tilt, design.md §5.4)
        self._last: ControlOutput | None = None

    # --- the step -----------------------------------------------------------------------------
    def update(self, nav: NavState, gyro_B: np.ndarray, accel_B: np.ndarray, ref: Reference,
               act_meas: ActuatorState | None = None) -> ControlOutput:
        """One control step; see the module docstring for the order.

        Parameters
        ----------
        nav : NavState
            Estimate (outer-loop feedback, IMU bias estimates).
        gyro_B, accel_B : ndarray, shape (3,)
            The latest raw IMU sample (B frame): rates [rad/s], specific force [m/s²].
        ref : Reference
            The trajectory at this step.
        act_meas : ActuatorState or None
            The measured actuator state at this step's time (ESC and servo feedback), or None
            when there is no fresh one. Used only with ``gains.act_feedback``.
        """
        # 1. the actuators' state now -> [L M N X Z] they make: measured (NI_ACT_FB = 1, when a
        # fresh sample is given; the model then continues from it) or modelled under the held command
        if self.gains.act_id:
            self._identify(act_meas)
        measured = (self.gains.act_feedback or bool(self.failed_actuators)) and act_meas is not None
        if measured and self.failed_actuators:
            self._hold_failed(act_meas)
        if measured:
            self.actuators.reset(act_meas)
            v_model = self.actuators.v
        else:
            v_model = self.actuators.step(*self._act_cmd)
        # 2. the INDI filter, 12 channels
        # (plain floats: the same IEEE operations as the array expressions, without the array overhead)
        gb, bg = gyro_B.tolist(), nav.gyro_bias.tolist()
        ab, ba = accel_B.tolist(), nav.accel_bias.tolist()
        p, q, r = gb[0] - bg[0], gb[1] - bg[1], gb[2] - bg[2]
        phi, theta, psi = nav.euler
        sf = math.sin(phi)
        x = [p, q, r, ab[0] - ba[0], ab[1] - ba[1], ab[2] - ba[2], *v_model.tolist(), sf]
        pos = nav.pos_W.tolist()
        vel = nav.vel_W.tolist()
        rp, rv, ra = ref.pos_W.tolist(), ref.vel_W.tolist(), ref.acc_W.tolist()
        check = sum(x) + sum(pos) + sum(vel) + theta + psi + sum(rp) + sum(rv) + sum(ra)
        if not math.isfinite(check + ref.theta + ref.theta_dot + ref.theta_ddot
                             + ref.psi + ref.psi_dot + ref.psi_ddot):
            return self._hold(np.full(5, math.nan))  # no state touched: filters, integrators, weights
        yl, ypl = self.filter.update_lists(x)
        inv_dt = self._inv_dt
        wd0 = ((yl[0] - ypl[0]) * inv_dt, (yl[1] - ypl[1]) * inv_dt, (yl[2] - ypl[2]) * inv_dt)  # Ω̇_0
        # τ_0 pairs with Ω̇_0 = (y_k − y_{k−1})/dt, which sits at t_k − dt/2 (NI_FILT_SYNC = 1 takes
        # the model moment at that instant, the filter's midpoint); û_0 pairs with the filtered
        # accelerometer y_k itself.
        if self.gains.filter_sync:
            tau0 = (0.5 * (yl[6] + ypl[6]), 0.5 * (yl[7] + ypl[7]), 0.5 * (yl[8] + ypl[8]))  # τ_0
        else:
            tau0 = (yl[6], yl[7], yl[8])
        u0 = (yl[9], yl[10])                                         # û_0 = (X_0, Z_0)
        # measured inertial acceleration: filtered specific force (B) rotated to W, plus gravity
        cf = math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        sp, cp = math.sin(psi), math.cos(psi)
        fx, fy, fz = yl[3], yl[4], yl[5]
        ax0 = ct * cp * fx + (sf * st * cp - cf * sp) * fy + (cf * st * cp + sf * sp) * fz
        ay0 = ct * sp * fx + (sf * st * sp + cf * cp) * fy + (cf * st * sp - sf * cp) * fz
        az0 = -st * fx + sf * ct * fy + cf * ct * fz - self._g
        # 3. x, z position INDI
        axd, azd = self.position.accel_des(pos[0], pos[2], vel[0], vel[2], rp[0], rp[2], rv[0], rv[2],
                                           ra[0], ra[2], integrate=not self._saturated)
        Y_model = self.actuators.Y
        if not self.gains.heading_frame:
            # paper decomposition (Eq. 27, 28-32): x, z by X, Z; world y by roll
            X, Z = self.position.forces((axd, azd), (ax0, az0), u0, phi, theta, psi)
            # 4. lateral loop -> phi_d
            v, v_ad, _, _ = self.lateral.pseudo_control(pos[1], vel[1], rp[1], rv[1], ra[1], (X, Y_model, Z),
                                                        rp, pos)
            phi_d, _ = self.lateral.invert_world(v, nav.euler, X, Y_model, Z, yl[11], ay0)
        else:
            # heading frame: rotate the world (x, y) pseudo-controls and measurements by −ψ
            v, v_ad, _, _ = self.lateral.pseudo_control(pos[1], vel[1], rp[1], rv[1], ra[1],
                                                        (u0[0], Y_model, u0[1]), rp, pos)
            axh, ayh = cp * axd + sp * v, -sp * axd + cp * v
            ax0h, ay0h = cp * ax0 + sp * ay0, -sp * ax0 + cp * ay0
            X, Z = self.position.forces_heading((axh, azd), (ax0h, az0), u0, phi, theta)
            phi_d, _ = self.lateral.invert_heading(ayh, phi, Y_model, Z, yl[11], ay0h)
        # 5. attitude INDI
        th_d, th_dd, th_ddd = ref.theta, ref.theta_dot, ref.theta_ddot
        cap = self._theta_cap
        if self.allocator.fixed_tilt:   # x through the pitch attitude (design.md §5.4)
            th_d, th_dd, th_ddd = theta + X_PITCH_SIGN * self._x_short, 0.0, 0.0
        if abs(th_d) > cap:
            th_d, th_dd, th_ddd = math.copysign(cap, th_d), 0.0, 0.0
        wdes = self.attitude.angular_accel_des(nav.euler, (p, q, r), (phi_d, th_d, ref.psi),
                                               (0.0, th_dd, ref.psi_dot), (0.0, th_ddd, ref.psi_ddot))
        tau = self.attitude.moment(wdes, wd0, tau0)
        demand = np.array((tau[0], tau[1], tau[2], X, Z))
        # 6. allocation
        if not all(map(math.isfinite, (tau[0], tau[1], tau[2], X, Z))):
            return self._hold(demand)
        res = self.allocator.allocate(demand, self.actuators)
        self._saturated = res.saturated
        if self.allocator.fixed_tilt:
            self._x_short = (X - float(res.achieved[3])) / max(abs(Z), 1e-3)
        self._act_cmd = (res.omega1, res.omega2, res.omega3, res.alpha1, res.alpha3, res.dbeta1, res.dbeta2,
                         res.dbeta3)
        out = ControlOutput(
            cmd=res.cmd, U=res.U, demand=demand, achieved=res.achieved, phi_d=phi_d, theta_d=th_d,
            v_ad=v_ad, accel_des=(axd, v, azd),
            delta_tau=(tau[0] - tau0[0], tau[1] - tau0[1], tau[2] - tau0[2]),
            delta_force=(X - u0[0], Z - u0[1]), omega_dot_des=wdes, omega_dot_0=wd0,
            saturated=res.saturated, act_measured=measured)
        self._last = out
        return out

    def fail_actuator(self, index: int, kind: str = "stuck") -> None:
        """Fly around a failed actuator (index of ``(ω1, ω2, ω3, α1, α3, δβ1, δβ2, δβ3)``, ``kind``
        stuck or off; design.md §5.4): from now on INDI takes the actuator state from the
        measurement (whatever NI_ACT_FB says) and the allocation is told, every step, the failed
        actuator's measured state: a stuck rotor speed is flown on its blade pitch, a stuck pitch
        on its rotor speed, a stuck tilt keeps its rotor's speed free along the measured tilt, a
        dead rotor is held at its measured U entries."""
        self.failed_actuators[int(index)] = kind

    def _hold_failed(self, m: ActuatorState) -> None:
        """The allocation's view of the failed actuators from their measured state (fail_actuator):
        ``stuck_speed`` / ``stuck_pitch`` per rotor, and fixed U entries (a main rotor's pair
        g_T ω² (cos α, sin α); the tail's g_T ω2|ω2|) for a dead rotor, ``fixed_tilt`` (the
        measured tilt, the speed free) for a stuck tilt."""
        al = self.allocator
        speeds = (m.omega1, m.omega2, m.omega3)
        pitches = (m.dbeta1, m.dbeta2, m.dbeta3)
        blades = (self.af.blade_main, self.af.blade_tail, self.af.blade_main)
        for i, kind in self.failed_actuators.items():
            if i <= 2 and kind != "off":   # stuck, wrong, slow: flown on its pitch
                al.stuck_speed[i] = speeds[i]
            elif i >= 5:
                al.stuck_pitch[i - 5] = pitches[i - 5]
            elif i in (3, 4):   # a stuck tilt: its rotor's speed still allocated along it
                al.fixed_tilt[0 if i == 3 else 2] = m.alpha1 if i == 3 else m.alpha3
            else:
                r = 1 if i == 1 else (0 if i in (0, 3) else 2)
                g = blades[r].ratios(pitches[r])[0]
                if r == 1:
                    al.fixed[4] = g * m.omega2 * abs(m.omega2)
                else:
                    w, a = (m.omega1, m.alpha1) if r == 0 else (m.omega3, m.alpha3)
                    j = 0 if r == 0 else 2
                    al.fixed[j], al.fixed[j + 1] = g * w * w * math.cos(a), g * w * w * math.sin(a)

    def _identify(self, act_meas: ActuatorState | None) -> None:
        """Feed the identifier (the command held since the last step, the measurement now) and
        let the actuator model take an identified time constant that differs from its own by
        more than ``act_id_tol`` (kept within [0.2, 10] x the airframe's; design.md §4.2)."""
        m = None if act_meas is None else (act_meas.omega1, act_meas.omega2, act_meas.omega3, act_meas.alpha1,
                                           act_meas.alpha3)
        ident = self.identifier
        ident.update(self._act_cmd[:5], m)
        if m is None:
            return
        model, tol = self.actuators, self.gains.act_id_tol
        tm, ts = ident.motor_tau, ident.servo_tau
        new_m, new_s = model.motor_tau, model.servo_tau
        if tm is not None and abs(tm / new_m - 1.0) > tol:
            new_m = min(max(tm, 0.2 * self.af.motor_tau), 10.0 * self.af.motor_tau)
        if self.slow_tilts:   # the pooled servo estimate has a slow tilt in it (design.md §5.4)
            ts = None
        if ts is not None and abs(ts / new_s - 1.0) > tol:
            new_s = min(max(ts, 0.2 * self.af.servo_tau), 10.0 * self.af.servo_tau)
        if new_m != model.motor_tau or new_s != model.servo_tau:
            model.set_time_constants(new_m, new_s)

    def _hold(self, demand: np.ndarray) -> ControlOutput:
        """Non-finite input or demand: hold the last command (or the modelled actuators) and
        flag it; the actuator model keeps following the held command."""
        U = self.actuators.U.copy()
        res = self.allocator.result_from_U(U, self.allocator.K @ U, True)
        res_cmd = self._last.cmd if self._last is not None else res.cmd
        nan3 = (math.nan, math.nan, math.nan)
        return ControlOutput(cmd=res_cmd, U=U, demand=demand, achieved=res.achieved, phi_d=math.nan,
                             theta_d=math.nan, v_ad=math.nan, accel_des=nan3, delta_tau=nan3,
                             delta_force=(math.nan, math.nan), omega_dot_des=nan3, omega_dot_0=nan3,
                             saturated=True, valid=False)
