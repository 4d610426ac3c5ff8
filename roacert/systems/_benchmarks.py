"""Control benchmarks of the neural-Lyapunov literature, with the published parameters.

Each plant has its equilibrium at the origin of the state, held by the input
``u_equilibrium``; ``closed_loop()`` closes it with the saturated LQR law
``u = sat(u_equilibrium - K x)`` of its linearization there, in continuous time or,
given ``dt``, as the discrete-time loop of one explicit step with the input held
over the step (and the discrete LQR of that step's linearization).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from roacert.systems._closed_loop import ClosedLoop, LinearFeedback, linearize_plant, lqr
from roacert.systems._discrete import check_step, explicit_step

__all__ = ["InvertedPendulum", "PathTracking", "Quadrotor2D", "CartPole",
           "TwoMachinePower", "Quadrotor3D"]


class _HeldInputStep:
    """``(x, u) -> x`` advanced by one explicit step of ``dx/dt = plant(x, u)``, ``u`` held."""

    def __init__(self, plant, dt, method):
        self.plant = plant
        self.dt = dt
        self.method = method

    def __call__(self, x, u):
        return explicit_step(lambda y: self.plant(y, u), x, self.dt, self.method)


class _Plant:
    """Shared machinery: the linearization, the LQR gain and the closed loop."""

    time = "continuous"
    #: default LQR weights, per class
    _Q = None
    _R = None

    def _bounds(self):  # (u_min, u_max, u_equilibrium) as arrays of shape (n_inputs,)
        raise NotImplementedError

    @property
    def u_min(self):
        """Lower bound of the input, ndarray of shape (n_inputs,)."""
        return self._bounds()[0]

    @property
    def u_max(self):
        """Upper bound of the input, ndarray of shape (n_inputs,)."""
        return self._bounds()[1]

    @property
    def u_equilibrium(self):
        """Input that holds the plant at the origin, ndarray of shape (n_inputs,)."""
        return self._bounds()[2]

    def linearization(self, dt=None, method="euler"):
        """``(A, B)`` of the plant at ``(0, u_equilibrium)``, of its step if ``dt`` is given.

        Returns
        -------
        A : ndarray of shape (dim, dim)
        B : ndarray of shape (dim, n_inputs)
        """
        plant = self.plant if dt is None else _HeldInputStep(self.plant,
                                                             check_step(dt, method), method)
        return linearize_plant(plant, self.dim, self.n_inputs, self.u_equilibrium)

    def lqr_gain(self, Q=None, R=None, dt=None, method="euler"):
        """LQR gain ``K`` (``u = u_equilibrium - K x``) of the linearization.

        Parameters
        ----------
        Q, R : array-like, default=None
            State and input weights; None for the class's defaults.
        dt : float, default=None
            None: the continuous-time LQR; a step length: the discrete LQR of the
            plant's one-step map (explicit ``method``, input held).
        method : {"euler", "rk4"}, default="euler"

        Returns
        -------
        K : ndarray of shape (n_inputs, dim)
        """
        A, B = self.linearization(dt, method)
        Q = np.diag(self._Q) if Q is None else Q
        R = np.diag(self._R) if R is None else R
        return lqr(A, B, Q, R, time="continuous" if dt is None else "discrete")

    def closed_loop(self, Q=None, R=None, dt=None, method="euler", saturate=True):
        """The plant under its saturated LQR law.

        Parameters
        ----------
        Q, R : array-like, default=None
            LQR weights; None for the class's defaults.
        dt : float, default=None
            None: the vector field of the loop; a step length: the map of one
            explicit step with the input held over it (``time="discrete"``), under
            the discrete LQR gain.
        method : {"euler", "rk4"}, default="euler"
        saturate : bool, default=True
            Clamp the input to ``[u_min, u_max]``.

        Returns
        -------
        loop : ClosedLoop
        """
        K = self.lqr_gain(Q, R, dt, method)
        lo, hi, eq = self._bounds()
        plant = self.plant if dt is None else _HeldInputStep(self.plant,
                                                             check_step(dt, method), method)
        return ClosedLoop(plant, LinearFeedback(K), dim=self.dim,
                          u_min=lo if saturate else None, u_max=hi if saturate else None,
                          u_equilibrium=eq, time="continuous" if dt is None else "discrete")

    def __repr__(self):
        params = ", ".join(f"{k}={v!r}" for k, v in vars(self).items())
        return f"{type(self).__name__}({params})"


class InvertedPendulum(_Plant):
    """Torque-controlled pendulum about its upright position.

    State ``(theta, theta_dot)`` with ``theta`` measured from upright, input the
    torque ``u``, ``|u| <= max_torque``::

        theta_ddot = (g / l) sin(theta) - b theta_dot / (m l^2) + u / (m l^2)

    Parameters
    ----------
    m : float, default=0.15
    l : float, default=0.5
    b : float, default=0.1
        Viscous damping.
    g : float, default=9.81
    max_torque : float, default=6.0

    Notes
    -----
    Parameters, input bound and LQR weights (``Q = I``, ``R = 100``) of the
    state-feedback pendulum of Yang et al. (ICML 2024,
    Verified-Intelligence/Lyapunov_Stable_NN_Controllers), whose model follows
    Tedrake's *Underactuated Robotics*.
    """

    dim = 2
    n_inputs = 1
    _Q = (1.0, 1.0)
    _R = (100.0,)

    def __init__(self, m=0.15, l=0.5, b=0.1, g=9.81, max_torque=6.0):  # noqa: E741
        self.m, self.l, self.b, self.g = float(m), float(l), float(b), float(g)
        self.max_torque = float(max_torque)

    def _bounds(self):
        return np.array([-self.max_torque]), np.array([self.max_torque]), np.zeros(1)

    def plant(self, x, u):
        """``dx/dt`` for states ``(batch, 2)`` and torques ``(batch, 1)``."""
        theta, omega = x[:, 0:1], x[:, 1:2]
        ml2 = self.m * self.l ** 2
        accel = (self.g / self.l) * torch.sin(theta) - (self.b / ml2) * omega + u / ml2
        return torch.cat((omega, accel), dim=1)


class PathTracking(_Plant):
    """Kinematic vehicle tracking a circular path (distance and angle errors).

    State ``(d_e, theta_e)``, input the steering ``u``, ``|u| <= max_steering``::

        d_e_dot     = v sin(theta_e)
        theta_e_dot = v u / L - cos(theta_e) / (R / v - sin(theta_e))

    The origin is held by ``u_equilibrium = L / R``.

    Parameters
    ----------
    speed : float, default=2.0
        ``v``.
    length : float, default=1.0
        ``L``, the wheelbase.
    radius : float, default=10.0
        ``R``, the radius of the path.
    max_steering : float, default=0.84

    Notes
    -----
    The model, parameters, bound on the applied input and LQR weights (``Q = I``,
    ``R = 1``) of the path-tracking benchmark of Yang et al. (ICML 2024) and of
    Wu et al., "Neural Lyapunov control for discrete-time systems" (NeurIPS 2023).
    """

    dim = 2
    n_inputs = 1
    _Q = (1.0, 1.0)
    _R = (1.0,)

    def __init__(self, speed=2.0, length=1.0, radius=10.0, max_steering=0.84):
        self.speed, self.length, self.radius = float(speed), float(length), float(radius)
        self.max_steering = float(max_steering)

    def _bounds(self):
        return (np.array([-self.max_steering]), np.array([self.max_steering]),
                np.array([self.length / self.radius]))

    def plant(self, x, u):
        """``dx/dt`` for states ``(batch, 2)`` and steering inputs ``(batch, 1)``."""
        theta = x[:, 1:2]
        v = self.speed
        d_dot = v * torch.sin(theta)
        theta_dot = v * u / self.length - torch.cos(theta) / (self.radius / v
                                                               - torch.sin(theta))
        return torch.cat((d_dot, theta_dot), dim=1)


class Quadrotor2D(_Plant):
    """Planar quadrotor with two rotor thrusts.

    State ``(x, y, theta, x_dot, y_dot, theta_dot)``, inputs the thrusts
    ``(u1, u2)`` in ``[0, 2.5 m g / 2]``::

        x_ddot     = -(u1 + u2) sin(theta) / m
        y_ddot     =  (u1 + u2) cos(theta) / m - g
        theta_ddot =  l (u1 - u2) / I

    Hover: ``u_equilibrium = (m g / 2, m g / 2)``.

    Parameters
    ----------
    mass : float, default=0.486
    length : float, default=0.25
        Rotor arm.
    inertia : float, default=0.00383
    gravity : float, default=9.81

    Notes
    -----
    Parameters, thrust bounds and LQR weights (``Q = diag(1, 1, 1, 10, 10, 10)``,
    ``R = diag(10, 10)``) of the 2-D quadrotor of Yang et al. (ICML 2024), after
    Dai et al., "Lyapunov-stable neural-network control" (RSS 2021).
    """

    dim = 6
    n_inputs = 2
    _Q = (1.0, 1.0, 1.0, 10.0, 10.0, 10.0)
    _R = (10.0, 10.0)

    def __init__(self, mass=0.486, length=0.25, inertia=0.00383, gravity=9.81):
        self.mass, self.length = float(mass), float(length)
        self.inertia, self.gravity = float(inertia), float(gravity)

    def _bounds(self):
        hover = self.mass * self.gravity / 2.0
        return np.zeros(2), np.full(2, 2.5 * hover), np.full(2, hover)

    def plant(self, x, u):
        """``dx/dt`` for states ``(batch, 6)`` and thrusts ``(batch, 2)``."""
        theta = x[:, 2:3]
        thrust = u[:, 0:1] + u[:, 1:2]
        ax = -thrust * torch.sin(theta) / self.mass
        ay = thrust * torch.cos(theta) / self.mass - self.gravity
        alpha = (self.length / self.inertia) * (u[:, 0:1] - u[:, 1:2])
        return torch.cat((x[:, 3:6], ax, ay, alpha), dim=1)


class CartPole(_Plant):
    """Cart-pole about its upright position, force on the cart.

    State ``(x, x_dot, theta, theta_dot)`` with ``theta`` from upright, input the
    force ``F``, ``|F| <= max_force``; with ``s = sin(theta)``, ``c = cos(theta)``::

        x_ddot     = (F + m_p s (l theta_dot^2 - g c)) / (m_c + m_p s^2)
        theta_ddot = (-F c - m_p l theta_dot^2 c s + (m_c + m_p) g s)
                     / (l (m_c + m_p s^2))

    Parameters
    ----------
    mass_cart : float, default=1.0
    mass_pole : float, default=0.1
    length : float, default=1.0
    gravity : float, default=9.8
    max_force : float, default=30.0

    Notes
    -----
    The point-mass pole model of Tedrake's *Underactuated Robotics* with the
    parameters and force bound of the cart-pole of Wu et al., "Neural Lyapunov
    control for discrete-time systems" (NeurIPS 2023; Euler steps of
    ``tau = 0.05`` there: ``closed_loop(dt=0.05)``), also a baseline of Yang et
    al. (ICML 2024). The LQR weights ``Q = I``, ``R = 1`` are our choice.
    """

    dim = 4
    n_inputs = 1
    _Q = (1.0, 1.0, 1.0, 1.0)
    _R = (1.0,)

    def __init__(self, mass_cart=1.0, mass_pole=0.1, length=1.0, gravity=9.8,
                 max_force=30.0):
        self.mass_cart, self.mass_pole = float(mass_cart), float(mass_pole)
        self.length, self.gravity = float(length), float(gravity)
        self.max_force = float(max_force)

    def _bounds(self):
        return np.array([-self.max_force]), np.array([self.max_force]), np.zeros(1)

    def plant(self, x, u):
        """``dx/dt`` for states ``(batch, 4)`` and forces ``(batch, 1)``."""
        theta, omega = x[:, 2:3], x[:, 3:4]
        s, c = torch.sin(theta), torch.cos(theta)
        mc, mp, l, g = self.mass_cart, self.mass_pole, self.length, self.gravity  # noqa: E741
        denom = mc + mp * s * s
        x_acc = (u + mp * s * (l * omega * omega - g * c)) / denom
        theta_acc = (-u * c - mp * l * omega * omega * c * s + (mc + mp) * g * s) / (l * denom)
        return torch.cat((x[:, 1:2], x_acc, omega, theta_acc), dim=1)


class TwoMachinePower:
    """Two-machine power system about its stable operating point (no input).

    ``dx1/dt = x2``, ``dx2/dt = -0.5 x2 - (sin(x1 + pi/3) - sin(pi/3))``: the
    origin is stable, the saddle at ``x1 = pi/3`` bounds its region of attraction.

    Parameters
    ----------
    damping : float, default=0.5
    delta : float, default=pi/3
        Operating angle.

    Notes
    -----
    The two-machine power system of the examples of LyZNet (Liu, Meng and Zhou,
    HSCC 2024). It is a system itself: ``closed_loop()`` returns it.
    """

    time = "continuous"
    dim = 2
    n_inputs = 0

    def __init__(self, damping=0.5, delta=math.pi / 3):
        self.damping = float(damping)
        self.delta = float(delta)

    def __call__(self, x):
        x1, x2 = x[:, 0:1], x[:, 1:2]
        return torch.cat((x2, -self.damping * x2
                          - (torch.sin(x1 + self.delta) - math.sin(self.delta))), dim=1)

    def plant(self, x, u=None):
        """The vector field; ``u`` (of width 0) is ignored."""
        return self(x)

    def closed_loop(self):
        """The system itself (it has no input)."""
        return self

    def __repr__(self):
        return f"TwoMachinePower(damping={self.damping!r}, delta={self.delta!r})"


class Quadrotor3D(_Plant):
    """Quadrotor rigid body with four rotor thrusts (12 states).

    State ``(p, rpy, v, omega)``: the position ``p`` and velocity ``v`` in the
    world frame, roll-pitch-yaw angles ``rpy`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``)
    and the body angular velocity ``omega``; inputs the thrusts ``u1..u4`` in
    ``[0, 3 m g / 4]``. With the total thrust ``T = sum(u)`` and the torques
    ``tau = (l (u2 - u4), l (u3 - u1), k (u1 - u2 + u3 - u4))``::

        p_dot     = v
        rpy_dot   = W(rpy) omega
        v_dot     = (0, 0, -g) + R(rpy) e3 T / m
        omega_dot = I^{-1} (tau - omega x I omega)

    with ``W`` the map from body rates to Euler-angle rates
    (``[[1, s_r t_p, c_r t_p], [0, c_r, -s_r], [0, s_r / c_p, c_r / c_p]]``). Hover:
    ``u_equilibrium = m g / 4`` each.

    Parameters
    ----------
    mass : float, default=0.468
    arm : float, default=0.225
        ``l``.
    inertia : tuple of float, default=(4.9e-3, 4.9e-3, 8.8e-3)
        Diagonal of ``I``.
    torque_ratio : float, default=1.1/29
        ``k``, yaw torque per unit thrust.
    gravity : float, default=9.81

    Notes
    -----
    The model and parameters of the quadrotor of Dai et al., "Lyapunov-stable
    neural-network control" (RSS 2021), taken from Tayebi and McGilvray,
    "Attitude stabilization of a VTOL quadrotor aircraft" (IEEE TCST 2006). The
    thrust bound ``3 m g / 4`` and the LQR weights (``Q = diag(10 * 6, 1 * 6)``,
    ``R = I``) are our choice.
    """

    dim = 12
    n_inputs = 4
    _Q = (10.0,) * 6 + (1.0,) * 6
    _R = (1.0,) * 4

    def __init__(self, mass=0.468, arm=0.225, inertia=(4.9e-3, 4.9e-3, 8.8e-3),
                 torque_ratio=1.1 / 29, gravity=9.81):
        self.mass, self.arm = float(mass), float(arm)
        self.inertia = tuple(float(i) for i in inertia)
        self.torque_ratio, self.gravity = float(torque_ratio), float(gravity)

    def _bounds(self):
        hover = self.mass * self.gravity / 4.0
        return np.zeros(4), np.full(4, 3.0 * hover), np.full(4, hover)

    def plant(self, x, u):
        """``dx/dt`` for states ``(batch, 12)`` and thrusts ``(batch, 4)``."""
        roll, pitch, yaw = x[:, 3:4], x[:, 4:5], x[:, 5:6]
        omega = x[:, 9:12]
        sr, cr = torch.sin(roll), torch.cos(roll)
        sp, cp = torch.sin(pitch), torch.cos(pitch)
        sy, cy = torch.sin(yaw), torch.cos(yaw)
        wx, wy, wz = omega[:, 0:1], omega[:, 1:2], omega[:, 2:3]
        rpy_dot = torch.cat((wx + (sr * wy + cr * wz) * sp / cp,
                             cr * wy - sr * wz,
                             (sr * wy + cr * wz) / cp), dim=1)
        thrust = u.sum(dim=1, keepdim=True) / self.mass
        # third column of R = Rz(yaw) Ry(pitch) Rx(roll)
        e3 = torch.cat((cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr), dim=1)
        v_dot = e3 * thrust - torch.cat((torch.zeros_like(thrust), torch.zeros_like(thrust),
                                         torch.full_like(thrust, self.gravity)), dim=1)
        u1, u2, u3, u4 = u[:, 0:1], u[:, 1:2], u[:, 2:3], u[:, 3:4]
        tau = torch.cat((self.arm * (u2 - u4), self.arm * (u3 - u1),
                         self.torque_ratio * (u1 - u2 + u3 - u4)), dim=1)
        inertia = torch.tensor(self.inertia, dtype=x.dtype, device=x.device)
        omega_dot = (tau - torch.linalg.cross(omega, inertia * omega)) / inertia
        return torch.cat((x[:, 6:9], rpy_dot, v_dot, omega_dot), dim=1)
