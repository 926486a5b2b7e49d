"""Per-joint servo estimates from commanded and measured positions: pure functions of arrays.

Each joint is read as a position servo: a second-order system that follows its target,

    q'' = ω² (target(t − L) − q) − 2 ζ ω q' + load,

where ``target`` is the 20 Hz command held between control ticks, L the command delay (ROS, op3_manager's cycle,
the servo bus), ω the servo's stiffness as a frequency (√(kp / inertia)), ζ its damping ratio, and ``load`` what
gravity and contacts push with (slowly varying; a constant per joint here). Sampled every Δ = 50 ms with the
command switching L after each tick, this system is *exactly* the difference equation

    y_k = a1 y_{k−1} + a2 y_{k−2} + b0 u_k + b1 u_{k−1} + b2 u_{k−2} + c,      a1 + a2 + b0 + b1 + b2 = 1,

(Cayley-Hamilton on the two-state transition; unit gain because a servo holds its target). The coefficients are
linear, so they come from least squares over sums that add up episode by episode (:class:`ServoStats`: a
robot's statistics can grow live, cost a few kB, and merge); (a1, a2) are the discrete poles and give ω and ζ,
the split of the b's between u_k, u_{k−1} and u_{k−2} gives L. On the simulated OP3 the unloaded joints (head,
arms) give L within 2 ms of the simulator's latency (5, 20 and 35 ms tried), the loaded leg joints read lower
(contact forces act like extra stiffness) but move by the same amount when the latency does.

Dead band / backlash: the same servo that pushes only on the part of its error beyond ±b. For b on a grid the
first-order form Δy_k = g1·dz(u_{k−1} − y_{k−1}, b) + g2·dz(u_k − y_{k−1}, b) + w·Δy_{k−1} + c is again
linear; the b whose fit leaves the least residual is the estimate (exact for the simulator's loose knee; friction
loss reads as a few mrad).

Tracking error: RMS(u − y) as commanded, and delay-compensated — the command shifted by the lag (0 … 4 ticks,
quarter-tick steps, interpolated) that best aligns it with the measurement; ``tracking_lag_ms`` is that lag.

Static error at walk-ready: mean(y − u) over ticks where the command is near walk-ready and neither command nor
joint moves: the sag under the standing load plus any dead band. A pure encoder zero offset does NOT show in any
joint signal — the servo closes its loop on the encoder, so commanded and measured agree while the joint itself
is elsewhere; it shows only in the body (the IMU's stance attitude), which ``wildwalk calibrate`` fits.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg import expm

from wildwalk.health.signals import JointSignals
from wildwalk.robot.base import CONTROL_DT, NUM_JOINTS
from wildwalk.robot.joint_limits import WALK_READY

LAGS = np.arange(0.0, 4.0001, 0.25)  # control ticks, for the delay-compensated tracking error
DEAD_BANDS = np.arange(0.0, 0.1001, 0.005)  # rad, the dead-band grid (refined between grid points)
MIN_STEPS = 100  # fewer transitions than this: no estimate
MIN_EXCITATION = 2e-3  # rad: std of the command-minus-position error below this: the joint was not exercised
STILL_COMMAND, STILL_JOINT, NEAR_READY = 0.005, 0.003, 0.1  # rad per tick, rad per tick, rad (static error)

# What :meth:`ServoStats.estimates` returns, per joint; units in the name's docs (README "wildwalk health").
METRICS = ("tracking_rms", "tracking_rms_comp", "tracking_lag_ms", "stiffness", "damping_ratio", "delay_ms",
           "dead_band", "static_error", "fit_rms", "steps")


def _deadzone(x: np.ndarray, b: float | np.ndarray) -> np.ndarray:
    return np.sign(x) * np.maximum(np.abs(x) - b, 0.0)


@dataclasses.dataclass
class ServoStats:
    """Sufficient statistics of the servo fits for 20 joints; ``add`` an episode's signals, ``merge`` two."""

    arx_g: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((NUM_JOINTS, 5, 5)))
    arx_h: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((NUM_JOINTS, 5)))
    arx_yy: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(NUM_JOINTS))
    arx_n: int = 0
    err_sq: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(NUM_JOINTS))  # Σ (u_k − y_{k−1})²
    err_sum: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(NUM_JOINTS))
    db_g: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((len(DEAD_BANDS), NUM_JOINTS, 4, 4)))
    db_h: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((len(DEAD_BANDS), NUM_JOINTS, 4)))
    lag_sq: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((len(LAGS), NUM_JOINTS)))
    lag_n: int = 0
    static_sum: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(NUM_JOINTS))
    static_n: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(NUM_JOINTS))

    def add(self, signals: JointSignals) -> None:
        """Accumulate one episode (transitions k = 3 … T; shorter episodes add nothing)."""
        y, u = signals.measured, signals.command
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u))):
            return  # a sensor fault: the episode is flagged invalid elsewhere; it says nothing about the servo
        t = len(signals)
        if t >= 3:
            y0, y1, y2 = y[3:], y[2:-1], y[1:-2]
            u0, u1, u2 = u[3:], u[2:-1], u[1:-2]
            dy = y0 - y1
            x = np.stack([-(y1 - y2), u0 - y1, u1 - y1, u2 - y1, np.ones_like(y1)], axis=-1)  # (N, 20, 5)
            self.arx_g += np.einsum("nji,njl->jil", x, x)
            self.arx_h += np.einsum("nji,nj->ji", x, dy)
            self.arx_yy += np.sum(dy * dy, axis=0)
            self.arx_n += len(dy)
            self.err_sq += np.sum((u0 - y1) ** 2, axis=0)
            self.err_sum += np.sum(u0 - y1, axis=0)
            e0, e1 = u0 - y1, u1 - y1
            for i, b in enumerate(DEAD_BANDS):
                xb = np.stack([_deadzone(e1, b), _deadzone(e0, b), y1 - y2, np.ones_like(y1)], axis=-1)
                self.db_g[i] += np.einsum("nji,njl->jil", xb, xb)
                self.db_h[i] += np.einsum("nji,nj->ji", xb, dy)
            still = ((np.abs(u0 - WALK_READY) < NEAR_READY) & (np.abs(u0 - u1) < STILL_COMMAND)
                     & (np.abs(dy) < STILL_JOINT))
            self.static_sum += np.sum(np.where(still, y0 - u0, 0.0), axis=0)
            self.static_n += np.sum(still, axis=0)
        first = int(np.ceil(LAGS[-1])) + 1
        if t >= first:
            k = np.arange(first, t + 1)
            for i, d in enumerate(LAGS):
                whole, frac = int(np.floor(d)), d - np.floor(d)
                shifted = (1 - frac) * u[k - whole] + frac * u[k - whole - 1]
                self.lag_sq[i] += np.sum((shifted - y[k]) ** 2, axis=0)
            self.lag_n += len(k)

    def merge(self, other: ServoStats) -> ServoStats:
        """The statistics of both (a new object)."""
        out = ServoStats()
        for field in dataclasses.fields(self):
            setattr(out, field.name, getattr(self, field.name) + getattr(other, field.name))
        return out

    @property
    def steps(self) -> int:
        return self.arx_n

    def estimates(self, dt: float = CONTROL_DT) -> dict[str, np.ndarray]:
        """Per joint (arrays of 20): the :data:`METRICS`; NaN where a joint was not exercised enough."""
        out = {name: np.full(NUM_JOINTS, np.nan) for name in METRICS}
        out["steps"][:] = self.arx_n
        n = self.arx_n
        if n < MIN_STEPS:
            return out
        mean_err = self.err_sum / n
        excited = np.sqrt(np.maximum(self.err_sq / n - mean_err**2, 0.0)) > MIN_EXCITATION
        if self.lag_n:
            rms = np.sqrt(self.lag_sq / self.lag_n)  # (lags, 20)
            out["tracking_rms"] = rms[0]
            best = np.argmin(rms, axis=0)
            out["tracking_rms_comp"] = rms[best, np.arange(NUM_JOINTS)]
            out["tracking_lag_ms"] = LAGS[best] * dt * 1000
        with np.errstate(invalid="ignore", divide="ignore"):
            out["static_error"] = np.where(self.static_n >= 20, self.static_sum / np.maximum(self.static_n, 1), np.nan)
        for j in np.flatnonzero(excited):
            theta = _solve(self.arx_g[j], self.arx_h[j])
            if theta is None:
                continue
            sse = max(self.arx_yy[j] - theta @ self.arx_h[j], 0.0)
            out["fit_rms"][j] = np.sqrt(sse / n)
            a2, b0, b1, b2, _ = theta
            omega, zeta, delay = servo_parameters(1.0 - a2 - b0 - b1 - b2, a2, (b0, b1, b2), dt)
            out["stiffness"][j], out["damping_ratio"][j], out["delay_ms"][j] = omega, zeta, delay * 1000
            sse_b = []
            for i in range(len(DEAD_BANDS)):
                w = _solve(self.db_g[i, j], self.db_h[i, j])
                sse_b.append(np.inf if w is None else self.arx_yy[j] - w @ self.db_h[i, j])
            out["dead_band"][j] = _refine_minimum(DEAD_BANDS, np.array(sse_b))
        return out


def _solve(g: np.ndarray, h: np.ndarray) -> np.ndarray | None:
    """Least squares from normal equations; None when they are singular (a regressor that never varied)."""
    scale = np.sqrt(np.maximum(np.diag(g), 1e-300))
    gs = g / np.outer(scale, scale)
    if not np.all(np.isfinite(gs)) or np.linalg.cond(gs) > 1e12:
        return None
    return np.linalg.solve(gs, h / scale) / scale


def _refine_minimum(grid: np.ndarray, values: np.ndarray) -> float:
    """The grid point of the least value, refined by a parabola through its neighbours (within their span)."""
    i = int(np.argmin(values))
    if not np.isfinite(values[i]):
        return float("nan")
    if 0 < i < len(grid) - 1 and np.all(np.isfinite(values[i - 1 : i + 2])):
        lo, mid, hi = values[i - 1 : i + 2]
        curv = lo - 2 * mid + hi
        if curv > 0:
            step = grid[1] - grid[0]
            return float(grid[i] + np.clip(0.5 * (lo - hi) / curv, -0.5, 0.5) * step)
    return float(grid[i])


def servo_parameters(a1: float, a2: float, b: tuple[float, float, float], dt: float = CONTROL_DT,
                     grid: int = 101) -> tuple[float, float, float]:
    """(ω rad/s, ζ, L s) of the second-order servo whose sampled difference equation has these coefficients
    (module docstring); NaNs where the poles are not those of a stable second-order servo."""
    det, tr = -a2, a1
    nan = (float("nan"),) * 3
    if not (0 < det < 1) or not np.isfinite(tr):
        return nan
    sigma = -np.log(det) / (2 * dt)  # ζω
    x = tr / (2 * np.sqrt(det))
    if x <= 1:
        omega = float(np.hypot(sigma, np.arccos(max(x, -1.0)) / dt))
    else:  # real poles (overdamped): cosh
        gamma = np.arccosh(x) / dt
        if gamma >= sigma:
            return nan
        omega = float(np.sqrt(sigma**2 - gamma**2))
    zeta = float(sigma / omega)
    bb = np.asarray(b, dtype=np.float64)
    if not (np.isfinite(bb).all() and abs(bb.sum()) > 1e-9):
        return omega, zeta, float("nan")
    delays = np.linspace(0.0, dt, grid)
    model = input_coefficients(omega, zeta, delays, dt)  # (grid, 3)
    err = np.sum((bb / bb.sum() - model / model.sum(axis=1, keepdims=True)) ** 2, axis=1)
    return omega, zeta, _refine_minimum(delays, err)


def input_coefficients(omega: float, zeta: float, delays: np.ndarray, dt: float = CONTROL_DT) -> np.ndarray:
    """(len(delays), 3): b0, b1, b2 of the sampled servo for each command delay (module docstring)."""
    a = np.array([[0.0, 1.0], [-omega * omega, -2 * zeta * omega]])
    bvec = np.array([0.0, omega * omega])
    delays = np.asarray(delays, dtype=np.float64)
    times = np.concatenate([[dt], dt - delays, delays])
    m = np.zeros((len(times), 3, 3))
    m[:, :2, :2] = a[None] * times[:, None, None]
    m[:, :2, 2] = bvec[None] * times[:, None]
    e = expm(m)
    phi = e[0, :2, :2]
    n = len(delays)
    decay_b, gain_b = e[1 : n + 1, :2, :2], e[1 : n + 1, :2, 2]  # over [L, Δ): e^{A(Δ−L)}, ∫ e^{Ar} B dr
    gain_l = e[n + 1 :, :2, 2]  # over [0, L)
    gain_a = np.einsum("nij,nj->ni", decay_b, gain_l)
    tr = np.trace(phi)
    b0 = gain_b[:, 0]
    b1 = (gain_b @ phi.T + gain_a - tr * gain_b)[:, 0]
    b2 = (gain_a @ phi.T - tr * gain_a)[:, 0]
    return np.stack([b0, b1, b2], axis=1)
