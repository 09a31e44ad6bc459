"""The adaptive MTN output-feedback tracking controller of Sun et al. (2023).

Longer than 700 lines because one sample of the law is one class on purpose: the
per-sample path below reads top to bottom in the paper's equation order, with its state
save/restore and its divergence checks beside it; split, one sample's arithmetic would
be spread over several files.

One sample of :meth:`MTNController.step` runs, in this order, for the sample time
``t_k = k h``:

1. the reference ``x_d .. x_d^(n)`` from the prefilter (or external derivatives), fed by
   ``y_ref`` or, with ``reference.max_rate`` or ``reference.max_accel`` set, by ``y_ref``
   shaped to those limits (:mod:`mtn_fmu.shaping`);
2. the MTN regressor ``eta(z_hat / sigma)`` at the differentiator's estimate (9)-(11);
3. the low-pass filters of (16)-(18), ``Psi_theta`` of (19) and ``F`` (20);
4. ``P`` and ``Q`` (21) and the estimation error ``S = P W_hat - Q`` (24);
5. the control (41) as corrected in the notes (erratum 2)::

       u = -k nu_hat - w1^T eta ([0, Lambda^T] e_hat - x_d^(n)) - w2^T eta,

   in scaled units, then saturated to ``[u_min, u_max]``;
6. the composite adaptive law (43) as ``dW/dt = Gamma (Phi nu_hat - beta_s S)``, by one
   explicit Euler step (the paper's discrete ``Delta W = -Step (beta S - Phi nu)`` with
   ``Step = h Gamma``);
7. the differentiator (8), the shaping and the prefilter advance with the new samples.

Discretisation
--------------
* Filters ``1/(1 + theta s)``: exact for a first-order hold of the sampled signals
  (``eta``, ``z_hat_n``) and exact for the zero-order-held applied ``u``, so the filtered
  regression ``u_theta = W*^T Psi_theta`` (19) holds at the sample times to ``O(h^2)``.
* ``P``, ``Q``: exact exponential decay over one sample with ``F Psi^T`` held.
* Prefilter ``w^n/(s + w)^n``: exact zero-order-hold discretisation.

Scaling
-------
With ``sigma_1..sigma_{n+1}`` and ``u_scale`` (notes, section 3) the weights are
dimensionless: ``w1^T eta = sigma_{n+1} / (u_scale B_n)`` and
``w2^T eta = A_n / (u_scale B_n)``. The reported ``inv_b_hat`` and ``a_over_b_hat`` are in
physical units.

Saturation rule
---------------
While ``u`` is clipped, the tracking-error term ``Phi nu_hat`` of (43) is frozen (the error
then reflects the limit, not the model: adapting on it winds the weights up), and the
identification term ``-beta_s S`` goes on with the *applied* (clipped) ``u`` in ``u_theta``,
which is what the plant really received.

Timing
------
``y_k`` is read at ``t_k``; the returned ``u_k`` is meant to be held over ``[t_k, t_{k+1})``;
no extra sample of delay is added. The differentiator estimate used at ``t_k`` is predicted
from measurements up to ``t_{k-1}`` (see :mod:`mtn_fmu.differentiator`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import mul
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.blas import daxpy, dger
from scipy.linalg.lapack import dposv
from scipy.signal import cont2discrete

from mtn_fmu.approximators import RBFBasis, bpnn_features, bpnn_initial_weights
from mtn_fmu.basis import MTNBasis
from mtn_fmu.differentiator import (
    differentiator_step,
    levant_gains,
    linear_observer,
    linear_observer_step,
    taylor_coefficients,
)
from mtn_fmu.errors import ControllerDivergedError, InputError, NonFiniteInputError
from mtn_fmu.parameters import ControllerStructure, MTNParameters, hurwitz_from_pole
from mtn_fmu.shaping import STATE_SIZE as SHAPE_STATE
from mtn_fmu.shaping import TrajectoryShaper, lead_coefficients

__all__ = ["ControllerOutput", "ControllerState", "MTNController", "StateLayout"]


class ControllerOutput(NamedTuple):
    """The signals of one controller sample (all in physical units)."""

    u: float  #: applied (saturated) control
    u_unsaturated: float  #: control before saturation
    z_hat: tuple[float, ...]  #: differentiator estimates z_hat_1 .. z_hat_{n+1}
    x_d: tuple[float, ...]  #: reference and its derivatives x_d .. x_d^(n)
    e: float  #: tracking error y - x_d of the sample (paper's e_1 with the measured y)
    nu: float  #: filtered error nu_hat of (35)
    inv_b_hat: float  #: identified 1/B_n, w1^T eta
    a_over_b_hat: float  #: identified A_n/B_n, w2^T eta
    w_norm: float  #: |W_hat|
    saturated: bool  #: whether u was clipped


@dataclass(frozen=True)
class StateLayout:
    """Where each part of the controller state lives in the flat state vector.

    The whole state is one float64 vector, so that copy, restore and serialisation are
    exact and cheap; the controller works on views into it. The leading block of scalars
    is read and written as one Python list per sample.
    """

    n: int
    terms: int
    ref_order: int
    filter_order: int
    hidden_weights: int = 0  #: BPNN hidden layer [V, b], zero for linear approximators

    #: leading scalars: sample counter, flags, and the previous samples of filtered signals
    HEAD = ("k", "initialised", "saturated", "zn_prev", "u_prev", "zd_prev", "prior_prev")

    def blocks(self) -> list[tuple[str, int]]:
        """``(name, size)`` of every block, in storage order."""
        m, nn = self.filter_order, self.terms
        return [
            ("head", len(self.HEAD)),
            ("zn_f", m),
            ("u_f", m),
            ("zd_f", m),
            ("prior_f", m),
            ("z_hat", self.n + 1),
            ("x_ref", self.ref_order),
            ("shape", SHAPE_STATE),
            ("eta_f", m * nn),
            ("eta_prev", nn),
            ("eta_now", nn),
            ("weights", 2 * nn),
            ("q", 2 * nn),
            ("p", 4 * nn * nn),
            ("hidden", self.hidden_weights),
        ]

    def __getattr__(self, name: str) -> slice:
        start = 0
        for block, size in self.blocks():
            if block == name:
                return slice(start, start + size)
            start += size
        raise AttributeError(name)

    @property
    def scalar_end(self) -> int:
        """End of the scalar part (head, filter scalars, observer, prefilter, shaping)."""
        return self.shape.stop

    @property
    def size(self) -> int:
        return sum(size for _, size in self.blocks())


@dataclass(frozen=True)
class ControllerState:
    """A snapshot of the controller state: restore it with :meth:`MTNController.set_state`."""

    structure: ControllerStructure
    vector: NDArray[np.float64]

    MAGIC = b"MTNS4\x00"  #: 4: the shaping's state after the prefilter's
    HEADER = 12  #: bytes after the magic: n, t, centres, hidden, approximator (8)

    def to_bytes(self) -> bytes:
        """Serialise: a header with the structure, then the raw float64 vector."""
        s = self.structure
        sizes = bytes([s.n, s.t, s.centres, s.hidden])
        header = self.MAGIC + sizes + s.approximator.encode().ljust(8, b"\x00")
        return header + self.vector.astype("<f8").tobytes()

    @classmethod
    def from_bytes(cls, data: bytes) -> ControllerState:
        """Inverse of :meth:`to_bytes`; raises ``ValueError`` on malformed data."""
        m = len(cls.MAGIC)
        if len(data) < m + cls.HEADER or data[:m] != cls.MAGIC:
            raise InputError("not a serialised MTN controller state")
        n, t, centres, hidden = data[m : m + 4]
        approximator = data[m + 4 : m + 12].rstrip(b"\x00").decode(errors="replace")
        structure = ControllerStructure(
            n=n, t=t, approximator=approximator, centres=centres, hidden=hidden
        )
        body = data[m + cls.HEADER :]
        if len(body) % 8:
            raise InputError(f"serialised state body of {len(body)} bytes is not float64 data")
        vector = np.frombuffer(body, dtype="<f8").astype(float)
        # the head every layout starts with: a whole sample counter, then two 0/1 flags
        if len(vector) < len(StateLayout.HEAD):
            raise InputError(f"serialised state of {len(vector)} values has no head")
        k, initialised, saturated = vector[:3]
        if not (math.isfinite(k) and k >= 0 and k == math.floor(k)) or not (
            initialised in (0.0, 1.0) and saturated in (0.0, 1.0)
        ):
            raise InputError("serialised state with a corrupt sample counter or flags")
        return cls(structure, vector)


class MTNController:
    """Adaptive MTN output-feedback tracking controller (one object per loop).

    Parameters
    ----------
    structure : ControllerStructure, optional
        Order ``n``, degree ``t`` and approximator (what sizes the state).
    params : MTNParameters, optional
        Tuning; the defaults work on the paper's hydraulic plant.

    Examples
    --------
    >>> ctrl = MTNController()
    >>> u = ctrl.step(y=0.0, y_ref=1.0)
    >>> ctrl.outputs.nu
    0.0
    """

    def __init__(
        self,
        structure: ControllerStructure | None = None,
        params: MTNParameters | None = None,
    ) -> None:
        self.structure = structure if structure is not None else ControllerStructure()
        self.params = params if params is not None else MTNParameters()
        self.params.check_structure(self.structure)
        n = self.structure.n
        self._bpnn = self.structure.approximator == "bpnn"
        self._precompute()
        hidden = self.structure.hidden * (n + 1) if self._bpnn else 0
        self.layout = StateLayout(
            n, self.structure.terms, self._ref_order, self._filter_order, hidden
        )
        lay = self.layout
        self._sl = {name: getattr(lay, name) for name, _ in lay.blocks()}
        self._scalar_end = lay.scalar_end
        self._state = np.zeros(self.layout.size)
        self._bind_views()
        self.reset()

    # -- construction -------------------------------------------------------------------

    def _precompute(self) -> None:
        p, n = self.params, self.structure.n
        s, ap = self.structure, p.approximator
        if s.approximator == "rbf":
            self.basis = RBFBasis(n, s.centres, ap.rbf_width, ap.rbf_span)
        elif s.approximator == "mtn":
            self.basis = MTNBasis(n, s.t)
        self._bp_rate = p.sample_time * ap.bp_rate
        h = p.sample_time
        self.h = h
        d = p.differentiator
        self._linear_observer = d.kind == "linear"
        if self._linear_observer:
            self._obs_f, self._obs_gain = linear_observer(n, d.bandwidth, h)
        else:
            self._gains = d.gains if d.gains is not None else levant_gains(n, d.L)
            self._taylor = taylor_coefficients(n, h, d.taylor)
        sig = p.scaling.sigmas(n)
        self._inv_sigma = tuple(1.0 / s for s in sig[:n])
        self._sigma_n = sig[n - 1]
        self._sigma_dot = sig[n]
        self._u_scale = p.scaling.u_scale
        self._lambda = p.control.coefficients(n)
        # first-order filter 1/(1 + theta s): a = exp(-h/theta); first-order-hold weights
        theta = p.filter.theta
        a = math.exp(-h / theta)
        self._fa = a
        self._fb0 = 1.0 - theta * (1.0 - a) / h  # weight of the newest sample
        self._fb1 = (1.0 - a) - self._fb0  # weight of the previous sample
        self._theta = theta
        self._filter_order = p.filter.order
        self._eta_cascade = _cascade_matrix(p.filter.order, a, self._fb0, self._fb1)
        self._filters_at_rest = p.filter.start == "rest"
        est = p.estimator
        self._decay = math.exp(-est.ell * h)
        self._pq_gain = est.beta_f * (1.0 - self._decay) / est.ell
        self._gamma = est.gamma
        self._adapt = h * est.gain
        self._adapt_s = h * est.gain * est.beta_s
        self._least_squares = est.law == "least_squares"
        self._w1_min = est.inv_b_min * self._u_scale_inv_b()
        self._w1_max = est.inv_b_max * self._u_scale_inv_b()
        self._ridge = est.ridge
        self._ridge_eye = est.ridge * np.eye(2 * self.structure.terms)
        # the prior A_n/B_n = sum a_i z_i in scaled units (w2^T eta is A_n/(u_scale B_n))
        self._prior = [a / self._u_scale for a in est.a_over_b(n)]
        self._w_prior = np.zeros(2 * self.structure.terms)
        self._w_prior[0] = est.inv_b_init * self._u_scale_inv_b()
        self._w_norm_max = est.w_norm_max
        self._k = p.control.k
        self._u_min, self._u_max = p.control.u_min, p.control.u_max
        self._external_ref = p.reference.mode == "external"
        self._observe_error = d.input == "error"
        self._start_from_y = p.reference.start == "measurement"
        self._zdot_from_filter = p.filter.zdot_source == "filter"
        # prefilter w^m/(s+w)^m (m >= n) in phase-variable form, exact ZOH discretisation
        w = p.reference.bandwidth
        m = n + 1 if p.reference.order is None else p.reference.order
        self._ref_order = m
        # (s + w)^m = a_0 + a_1 s + .. + s^m, the same binomial rule as the default Lambda
        coeffs = hurwitz_from_pole(m + 1, w)
        a_mat = np.zeros((m, m))
        a_mat[:-1, 1:] = np.eye(m - 1)
        a_mat[-1, :] = [-c for c in coeffs]
        b_vec = np.zeros((m, 1))
        b_vec[-1, 0] = w**m
        ad, bd, *_ = cont2discrete((a_mat, b_vec, np.eye(m), np.zeros((m, 1))), h, "zoh")
        self._ref_ad = ad.tolist()
        self._ref_bd = bd[:, 0].tolist()
        self._ref_row = a_mat[-1].tolist()
        self._ref_in = float(w**m)
        shaper = TrajectoryShaper(p.reference.max_rate, p.reference.max_accel, h)
        self._shaper = shaper if shaper.active else None
        self._lead = lead_coefficients(p.reference.lead, m, w)

    def _bind_views(self) -> None:
        lay, s = self.layout, self._state
        nn = self.structure.terms
        self._eta_prev = s[lay.eta_prev]
        m = self._filter_order
        self._eta_f = s[lay.eta_f].reshape(m, nn)
        # stages, previous and current eta as one (m + 2) x N array: one product per sample
        self._eta_stack = s[lay.eta_f.start : lay.eta_now.stop].reshape(m + 2, nn)
        self._eta_now = s[lay.eta_now]
        self._w = s[lay.weights]
        self._w1 = self._w[:nn]
        self._w2 = self._w[nn:]
        self._w_blocks = self._w.reshape(2, nn)
        self._q = s[lay.q]
        # P is symmetric, so its C-ordered view transposed is a Fortran array BLAS can update
        self._p = s[lay.p].reshape(2 * nn, 2 * nn)
        self._p_fortran = self._p.T
        self._psi = np.zeros(2 * nn)
        self._psi1 = self._psi[:nn]
        self._psi2 = self._psi[nn:]
        self._s_err = np.zeros(2 * nn)
        nh = self.structure.hidden if self._bpnn else 0
        hid = s[lay.hidden]
        self._hidden_v = hid[: nh * self.structure.n].reshape(nh, self.structure.n)
        self._hidden_b = hid[nh * self.structure.n :]
        self._zs = np.zeros(self.structure.n)

    #: Parameters that shape the state itself: they can only change with a new controller.
    STATE_DEFINING = (
        "sample_time",
        "filter.order",
        "reference.order",
        "reference.mode",
        "differentiator.input",
    )

    def set_parameters(self, params: MTNParameters) -> None:
        """Retune while running: new parameters, the state kept as it is.

        Raises ``ValueError`` (and changes nothing) if ``params`` is invalid for this
        structure or changes one of :attr:`STATE_DEFINING`.
        """
        params.check_structure(self.structure)
        n = self.structure.n
        for path in self.STATE_DEFINING:
            new, now = _attr(params, path), _attr(self.params, path)
            if path == "reference.order":  # None means n + 1
                new, now = new or n + 1, now or n + 1
            if new != now:
                raise InputError(f"{path} cannot change while running: reset the controller")
        old = self.params
        self.params = params
        try:
            self._precompute()
        except Exception:
            self.params = old
            self._precompute()
            raise

    def reset(self) -> None:
        """Back to the initial state (before the first sample)."""
        self._state[:] = 0.0
        if self._bpnn:
            ap, s = self.params.approximator, self.structure
            self._state[self._sl["hidden"]] = bpnn_initial_weights(
                s.n, s.hidden, ap.bp_init, ap.bp_seed
            )
        self._w[:] = self._w_prior
        n = self.structure.n
        self._out = ControllerOutput(
            0.0, 0.0, (0.0,) * (n + 1), (0.0,) * (n + 1), 0.0, 0.0, 0.0, 0.0, 0.0, False
        )
        self._failed = False

    def _u_scale_inv_b(self) -> float:
        # w1^T eta = sigma_{n+1} / (u_scale B_n) = (sigma_{n+1} / u_scale) * (1 / B_n)
        return self._sigma_dot / self._u_scale

    # -- state --------------------------------------------------------------------------

    def get_state(self) -> ControllerState:
        """An exact copy of the current state."""
        return ControllerState(self.structure, self._state.copy())

    def set_state(self, state: ControllerState) -> None:
        """Restore a state from :meth:`get_state` (or :meth:`ControllerState.from_bytes`)."""
        if state.structure != self.structure:
            raise InputError(f"state is for {state.structure}, this controller is {self.structure}")
        vec = np.asarray(state.vector, dtype=float)
        if vec.shape != self._state.shape:
            raise InputError(f"state vector has shape {vec.shape}, expected {self._state.shape}")
        self._state[:] = vec
        self._failed = False
        self._out = self._out._replace(w_norm=math.sqrt(float(self._w.dot(self._w))))

    @property
    def time(self) -> float:
        """``t_k = k h`` of the next sample (from the step counter, no drift)."""
        return self._state[0] * self.h

    @property
    def diverged(self) -> bool:
        """Whether a sample diverged (every further :meth:`step` refuses until
        :meth:`reset` or :meth:`set_state`)."""
        return self._failed

    @property
    def samples(self) -> int:
        """How many samples have been taken."""
        return int(self._state[0])

    @property
    def weights(self) -> NDArray[np.float64]:
        """A copy of ``W_hat = [w1; w2]`` (scaled units)."""
        return self._w.copy()

    @property
    def outputs(self) -> ControllerOutput:
        """The signals of the last sample."""
        return self._out

    # -- the sample ---------------------------------------------------------------------

    def step(
        self, y: float, y_ref: float, y_ref_derivatives: tuple[float, ...] | None = None
    ) -> float:
        """Take one sample: read ``y`` and ``y_ref`` at ``t_k``, return ``u`` for ``[t_k, t_k+h)``.

        Parameters
        ----------
        y : float
            Measured output.
        y_ref : float
            Reference to track.
        y_ref_derivatives : tuple of n floats, optional
            ``y_ref', .., y_ref^(n)``; required when ``reference.mode == 'external'``.

        Raises
        ------
        NonFiniteInputError
            If an input is NaN or infinite; the state is left unchanged.
        ControllerDivergedError
            If the state diverged; :meth:`reset` or :meth:`set_state` before going on.
        """
        y, y_ref = self._checked_inputs(y, y_ref)
        n = self.structure.n
        if self._external_ref:
            if y_ref_derivatives is None or len(y_ref_derivatives) != n:
                raise InputError(f"reference.mode 'external' needs {n} derivatives of y_ref")
            ders = [float(v) for v in y_ref_derivatives]
            if not all(math.isfinite(v) for v in ders):
                raise NonFiniteInputError(f"non-finite y_ref derivatives: {ders!r}")
        head = self._read_head(y, y_ref)
        x_ref = head[self._sl["x_ref"]]
        # the prefilter's input over the sample: y_ref, or y_ref shaped to the limits
        shape = self._sl["shape"]
        shaper = self._shaper
        if shaper is None:
            ref_in, shape_next = y_ref, [y_ref, 0.0, y_ref, 0.0]
        else:
            now = head[shape]
            shape_next = shaper.step(*now, y_ref)
            if self._lead is None:
                ref_in = now[0]
            else:
                ref_in = shaper.lead_input(now[0], now[1], shape_next[1], *self._lead)

        # 1. reference x_d .. x_d^(n)
        if self._external_ref:
            x_d = [y_ref, *ders]
        elif self._ref_order > n:
            x_d = x_ref[: n + 1]
        else:
            top = self._ref_in * ref_in
            for c, xv in zip(self._ref_row, x_ref, strict=True):
                top += c * xv
            x_d = [*x_ref, top]

        # the observer runs on y - x_d when differentiating the error: the known reference
        # derivatives are added back, so its gains need only bound the error's derivative
        z_int = head[self._sl["z_hat"]]
        if self._observe_error:
            z = [zi + xi for zi, xi in zip(z_int, x_d, strict=True)]
            diff_input = y - x_d[0]
        else:
            z = z_int
            diff_input = y
        prior = sum(map(mul, self._prior, z[:n]))
        eta = self._observe(head, z, prior)

        # 5. control (41), corrected: Phi = [eta (sum Lambda_i e_{i+1} - x_d^(n)); eta]
        e_hat = [zi - xi for zi, xi in zip(z[:n], x_d[:n], strict=True)]
        nu = e_hat[n - 1]
        lam_e = 0.0
        for i, lam in enumerate(self._lambda):
            nu += lam * e_hat[i]
            lam_e += lam * e_hat[i + 1]
        c1 = (lam_e - x_d[n]) / self._sigma_dot
        nu_s = nu / self._sigma_n
        w1_eta, w2_eta = (self._w_blocks @ eta).tolist()
        w2_eta += prior
        u_bar = -self._k * nu_s - c1 * w1_eta - w2_eta
        u_raw = self._u_scale * u_bar
        u = min(max(u_raw, self._u_min), self._u_max)
        saturated = u != u_raw

        # 6. adaptive law (43): W += h Gamma (Phi nu - beta_s S), Phi nu frozen when clipped
        if not saturated:
            step_nu = self._adapt * nu_s
            daxpy(eta, self._w1, a=step_nu * c1)
            daxpy(eta, self._w2, a=step_nu)
            if self._bpnn:
                self._back_propagate(eta, c1, nu_s)
        w_norm = self._adapt_on_s()
        w_norm = self._project(eta, w_norm)

        # 7. prefilter advances with its input; the shaping with y_ref (without limits its
        # state follows y_ref, so that setting a limit while running starts from there)
        if not self._external_ref:
            head[self._sl["x_ref"]] = [
                sum(map(mul, row, x_ref), b * ref_in)
                for row, b in zip(self._ref_ad, self._ref_bd, strict=True)
            ]
            head[shape] = shape_next
        self._commit(head, diff_input, z_int, z, eta, u, saturated)
        self._out = ControllerOutput(
            u,
            u_raw,
            tuple(z),
            tuple(x_d),
            y - x_d[0],
            nu,
            w1_eta * self._u_scale / self._sigma_dot,
            w2_eta * self._u_scale,
            w_norm,
            saturated,
        )
        self._check_divergence(u_raw, w_norm, head)
        return u

    def identify(self, y: float, u: float) -> float:
        """One sample of identification only (no control): the plant runs open loop.

        ``y`` is measured at ``t_k`` and ``u`` is the input the plant receives over
        ``[t_k, t_{k+1})``. The observer, filters and ``P``, ``Q``, ``S`` run as in
        :meth:`step`; the weights follow the ``S`` part of (43),
        ``dW/dt = -Gamma beta_s S``, i.e. the law (26).
        Returns the identified ``1/B_n`` at ``z_hat``.
        """
        y, u = self._checked_inputs(y, u)
        if self._observe_error:
            raise InputError(
                "identify() runs open loop without a reference: build the controller with "
                "differentiator.input = 'output'"
            )
        head = self._read_head(y, y)
        z = head[self._sl["z_hat"]]
        n = self.structure.n
        prior = sum(map(mul, self._prior, z[:n]))
        eta = self._observe(head, z, prior)
        w_norm = self._adapt_on_s()
        self._commit(head, y, z, z, eta, u, False)
        w1_eta = float(self._w1.dot(eta))
        inv_b = w1_eta * self._u_scale / self._sigma_dot
        self._out = ControllerOutput(
            u,
            u,
            tuple(z),
            (0.0,) * (n + 1),
            0.0,
            0.0,
            inv_b,
            (float(self._w2.dot(eta)) + prior) * self._u_scale,
            w_norm,
            False,
        )
        self._check_divergence(u, w_norm, head)
        return inv_b

    # -- the parts of a sample ------------------------------------------------------------

    def _checked_inputs(self, a: float, b: float) -> tuple[float, float]:
        if self._failed:
            raise ControllerDivergedError("controller diverged earlier: reset or restore it")
        a, b = float(a), float(b)
        if not (math.isfinite(a) and math.isfinite(b)):
            raise NonFiniteInputError(f"non-finite input: {a!r}, {b!r}")
        return a, b

    def _read_head(self, y: float, y_ref: float) -> list[float]:
        """The scalar state as a list; on the first sample, the observer and the prefilter
        start at rest at the measurement (or at ``y_ref``, see ``reference.start``)."""
        head = self._state[: self._scalar_end].tolist()
        if not head[1]:
            n = self.structure.n
            start = y if self._start_from_y else y_ref
            head[self._sl["x_ref"]] = [start] + [0.0] * (self._ref_order - 1)
            head[self._sl["shape"]] = [start, 0.0, y_ref, 0.0]
            first = y - start if self._observe_error else y
            head[self._sl["z_hat"]] = [first] + [0.0] * n
        return head

    def _observe(self, head: list[float], z: list[float], prior_now: float) -> NDArray:
        """Steps 2-4: regressor, filters (16)-(19), F (20), P and Q (21) and S (24);
        ``prior_now`` is the prior ``A_n/B_n`` at ``z`` (scaled)."""
        n = self.structure.n
        sl = self._sl
        _, initialised, _, zn_prev, u_prev, zd_prev, prior_prev = head[:7]

        # 2. regressor eta(z_hat / sigma), (9)-(11)
        zs = list(map(mul, z, self._inv_sigma))
        if self._bpnn:
            self._zs[:] = zs[:n]
            eta = bpnn_features(self._zs, self._hidden_v, self._hidden_b)
        else:
            eta = np.array(self.basis.evaluate_scaled(zs))
        if not initialised:
            self._eta_prev[:] = eta
            zn_prev, zd_prev, prior_prev = z[n - 1], z[n], prior_now
            if self._filters_at_rest:
                # as if at rest before t_0: a filtered constant is then that constant, which
                # keeps Lemma 1 (17) exact for the constant term of eta from the first sample
                self._eta_f[:] = eta
                head[sl["zn_f"]] = [zn_prev] * self._filter_order
                head[sl["zd_f"]] = [zd_prev] * self._filter_order
                head[sl["prior_f"]] = [prior_prev] * self._filter_order

        # 3. filters (16)-(18), in a cascade of `order` stages, and Psi_theta (19)
        fa, fb0, fb1 = self._fa, self._fb0, self._fb1
        self._eta_now[:] = eta
        self._eta_f[:] = self._eta_cascade @ self._eta_stack
        eta_th = self._eta_f[-1]
        zn_f, u_f, zd_f = head[sl["zn_f"]], head[sl["u_f"]], head[sl["zd_f"]]
        pr_f = head[sl["prior_f"]]
        zn_in, zn_old, zd_in, zd_old = z[n - 1], zn_prev, z[n], zd_prev
        pr_in, pr_old = prior_now, prior_prev
        # u is held over the sample: the first stage is exact for a zero-order hold
        u_in, u_old, u_b0, u_b1 = u_prev, u_prev, 1.0 - fa, 0.0
        for j in range(self._filter_order):
            zn_new = fa * zn_f[j] + fb0 * zn_in + fb1 * zn_old
            zd_new = fa * zd_f[j] + fb0 * zd_in + fb1 * zd_old
            pr_new = fa * pr_f[j] + fb0 * pr_in + fb1 * pr_old
            u_new = fa * u_f[j] + u_b0 * u_in + u_b1 * u_old
            zn_old, zd_old, pr_old, u_old = zn_f[j], zd_f[j], pr_f[j], u_f[j]
            zn_f[j], zd_f[j], pr_f[j], u_f[j] = zn_new, zd_new, pr_new, u_new
            zn_in, zd_in, pr_in, u_in = zn_new, zd_new, pr_new, u_new
            u_b0, u_b1 = fb0, fb1
        u_theta = u_f[-1]
        if self._zdot_from_filter:
            # d/dt of the last stage = (its input - its output) / theta, (16)
            zn_last_in = zn_f[-2] if self._filter_order > 1 else z[n - 1]
            zdot = (zn_last_in - zn_f[-1]) / self._theta / self._sigma_dot
        else:
            zdot = zd_f[-1] / self._sigma_dot
        np.multiply(eta_th, zdot, out=self._psi1)
        np.negative(eta_th, out=self._psi2)
        head[sl["zn_f"]], head[sl["u_f"]], head[sl["zd_f"]] = zn_f, u_f, zd_f
        head[sl["prior_f"]] = pr_f
        head[6] = prior_now

        # 4. F (20), P and Q (21), S (24)
        psi = self._psi
        g = self._pq_gain / (float(psi.dot(psi)) + self._gamma)
        self._p *= self._decay
        dger(g, psi, psi, a=self._p_fortran, overwrite_a=1)
        q = self._q
        q *= self._decay
        # the regression (19) of what the prior leaves: u_theta + (A/B prior)_theta
        daxpy(psi, q, a=g * (u_theta / self._u_scale + pr_f[-1]))
        np.dot(self._p, self._w, out=self._s_err)
        self._s_err -= q
        return eta

    def _back_propagate(self, eta: NDArray, c1: float, nu_s: float) -> None:
        """BPNN hidden layer: the tracking error back-propagated through ``W^T Phi``."""
        sensitivity = (c1 * self._w1[1:] + self._w2[1:]) * (1.0 - eta[1:] ** 2)
        step = self._bp_rate * nu_s
        self._hidden_v += np.outer(step * sensitivity, self._zs)
        self._hidden_b += step * sensitivity

    def _project(self, eta: NDArray, w_norm: float) -> float:
        """Projection onto ``1/B_max <= w1^T eta <= 1/B_min``: the identified ``1/B_n`` at the
        current ``z_hat`` stays within the bounds that assumption ``0 < B_min <= B_n <= B_max``
        gives it (the smallest change of ``w1``, along ``eta``; Ioannou & Sun 1996,
        Sec. 4.10)."""
        w1_eta = float(self._w1.dot(eta))
        if w1_eta < self._w1_min:
            target = self._w1_min
        elif w1_eta > self._w1_max:
            target = self._w1_max
        else:
            return w_norm
        daxpy(eta, self._w1, a=(target - w1_eta) / float(eta.dot(eta)))
        return math.sqrt(float(self._w.dot(self._w)))

    def _adapt_on_s(self) -> float:
        """The ``S`` part of (43) (one Euler step) with the prior; returns ``|W_hat|``.

        ``gradient`` is the paper's ``-beta_s S`` with sigma-modification towards the prior
        ``W_0``, ``-beta_s (S + rho (W - W_0))`` (Ioannou & Sun, *Robust Adaptive Control*,
        1996, Sec. 8.4.1). ``least_squares`` is the normalised
        ``-beta_s (P + rho I)^{-1} (S + rho (W - W_0))``: since ``S = P W - Q`` it moves ``W``
        towards the regularised least-squares solution ``(P + rho I)^{-1} (Q + rho W_0)`` at
        the same rate in every direction, where the gradient converges at
        ``beta_s lambda_i(P)``, i.e. hardly at all along the weakly excited directions that
        carry ``1/B_n`` (Sec. 4.3.6, least squares with forgetting); directions that the run
        does not excite (``lambda_i(P) << rho``) stay at the prior.
        """
        w = self._w
        err = self._s_err
        daxpy(w, err, a=self._ridge)
        daxpy(self._w_prior, err, a=-self._ridge)
        if self._least_squares:
            # Cholesky solve (LAPACK dposv); info != 0 only if rounding cost P + rho I its
            # definiteness, and then this sample takes no step
            _, step, info = dposv(self._p + self._ridge_eye, err, overwrite_a=1)
            if info == 0:
                daxpy(step, w, a=-self._adapt_s)
        else:
            daxpy(err, w, a=-self._adapt_s)
        return math.sqrt(float(w.dot(w)))

    def _commit(
        self,
        head: list[float],
        diff_input: float,
        z_int: list[float],
        z: list[float],
        eta: NDArray,
        u: float,
        sat: bool,
    ) -> None:
        """Step 7: the differentiator (8) advances with its new input; the scalars are stored."""
        n = self.structure.n
        self._eta_prev[:] = eta
        if self._linear_observer:
            head[self._sl["z_hat"]] = linear_observer_step(
                z_int, diff_input, self._obs_f, self._obs_gain
            )
        else:
            head[self._sl["z_hat"]] = differentiator_step(
                z_int, diff_input, self._gains, self.h, self._taylor
            )
        head[:6] = [head[0] + 1.0, 1.0, float(sat), z[n - 1], u, z[n]]
        self._state[: self._scalar_end] = head

    def _check_divergence(self, u: float, w_norm: float, head: list[float]) -> None:
        # the whole state, not only the scalars: a block that overflows after u was formed
        # (the prefilter's next x_ref, the law's next Q) would otherwise leave a state that
        # is neither finite nor marked diverged (found by the native FMU's fuzzer)
        if not (
            math.isfinite(u)
            and w_norm <= self._w_norm_max
            and math.isfinite(float(self._state.sum()))
        ):
            self._failed = True
            raise ControllerDivergedError(
                f"controller diverged at t={(head[0] - 1) * self.h:.6g} s: u={u!r}, |W|={w_norm!r}"
            )


def _cascade_matrix(order: int, a: float, b0: float, b1: float) -> NDArray[np.float64]:
    """Rows: the ``order`` stages of ``1/(1 + theta s)`` after one sample, as combinations of
    ``[stage_1 .. stage_m, eta_prev, eta_now]`` (first-order-hold weights ``b0``, ``b1``)."""
    width = order + 2
    old_in = np.zeros(width)
    new_in = np.zeros(width)
    old_in[order] = 1.0  # eta_prev
    new_in[order + 1] = 1.0  # eta_now
    rows = []
    for j in range(order):
        own = np.zeros(width)
        own[j] = 1.0
        row = a * own + b0 * new_in + b1 * old_in
        rows.append(row)
        old_in, new_in = own, row
    return np.array(rows)


def _attr(record: object, path: str) -> object:
    for part in path.split("."):
        record = getattr(record, part)
    return record
