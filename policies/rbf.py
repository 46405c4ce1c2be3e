"""Gaussian radial-basis-function network (paper eq. 1–4, 57, 65).

    y = Ŵᵀφ(χ),   φ_j(χ) = exp(−‖χ − c_j‖²/δ_j²)                       (eq. 1, 2)

In ANNPFTIC the network approximates the unknown inner-loop dynamics H(χ) of eq. (56) with the
input χ = (q, q̇, q̇_v, q̈̂_v, θ̂) ∈ ℝ¹⁰ and output ∈ ℝ² (one torque per joint), and its weights adapt
online with

    Ŵ̇ = +Γ_W·φ(χ)·r_qᵀ                                                 (eq. 65, sign corrected)

**Deviation from the paper.** Eq. (65) is printed with a minus sign. From eq. (60),
H − Ŵᵀφ = W*ᵀφ + ε − Ŵᵀφ = +W̃ᵀφ + ε (the printed −W̃ᵀφ is a slip, errata E3); the Lyapunov term
r_qᵀW̃ᵀφ is then cancelled by tr(W̃ᵀΓ_W⁻¹W̃̇) only if Ŵ̇ = +Γ_W φ r_qᵀ (W̃̇ = −Ŵ̇). This is the usual
sign in NN control of manipulators; with the printed sign the network pushes the error up instead
of down (``tests/test_building_blocks.py``: ``test_corrected_weight_law_learns_and_printed…``).

§5's network: 20 neurons with centres "chosen as 20 points of uniform distribution in [−5, 5]",
i.e. c_j = (s_j, …, s_j) with s_j evenly spaced on [−5, 5] (errata D5), widths δ_j = 5, Ŵ(0) = 0,
Γ_W = 0.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forcetrack.envs.checks import (
    check_finite,
    check_non_negative,
    check_positive,
    check_positive_int,
)
from forcetrack.envs.jit import njit

N_INPUTS = 10
# The network's input χ = [q, q̇_r, q̈_r, l̂] (eq. 27's Z, inner_loop writes it): their indices.
CHI_Q1, CHI_Q2, CHI_DQ1, CHI_DQ2, CHI_QV1, CHI_QV2, CHI_QA1, CHI_QA2, CHI_L1, CHI_L2 = range(
    N_INPUTS
)
N_OUTPUTS = 2


@dataclass(frozen=True)
class RBFConfig:
    """Shape and learning rate of the network: ``n_neurons`` centres on the diagonal of
    [``centre_low``, ``centre_high``]^10, common width ``width``, learning rate ``learning_rate``
    (Γ_W; 0 switches learning off)."""

    n_neurons: int = 20
    centre_low: float = -5.0
    centre_high: float = 5.0
    width: float = 5.0
    learning_rate: float = 0.2

    def __post_init__(self) -> None:
        check_positive_int("rbf.n_neurons", self.n_neurons)
        low = check_finite("rbf.centre_low", self.centre_low)
        if low > check_finite("rbf.centre_high", self.centre_high):
            raise ValueError(
                f"rbf.centre_low must not exceed rbf.centre_high, got {self.centre_low!r} > "
                f"{self.centre_high!r}"
            )
        check_positive("rbf.width", self.width)
        check_non_negative("rbf.learning_rate", self.learning_rate)

    def centres(self, n_inputs: int = N_INPUTS) -> np.ndarray:
        """Centre matrix, shape (n_neurons, n_inputs) (10 inputs for the two-link arm)."""
        diagonal = np.linspace(self.centre_low, self.centre_high, self.n_neurons)
        return np.repeat(diagonal[:, None], n_inputs, axis=1)

    def inverse_width_squared(self) -> np.ndarray:
        """1/δ_j², shape (n_neurons,)."""
        return np.full(self.n_neurons, 1.0 / self.width**2)


@njit(cache=True, error_model="numpy")
def rbf_features(
    chi: np.ndarray, centres: np.ndarray, inverse_width_squared: np.ndarray, phi: np.ndarray
) -> None:
    """φ(χ) of eq. (2) into ``phi`` (no allocation)."""
    for j in range(centres.shape[0]):
        distance = 0.0
        for i in range(chi.shape[0]):
            d = chi[i] - centres[j, i]
            distance += d * d
        phi[j] = math.exp(-distance * inverse_width_squared[j])


@njit(cache=True, error_model="numpy", inline="always")
def rbf_output(weights: np.ndarray, phi: np.ndarray) -> tuple[float, float]:
    """Ŵᵀφ (eq. 4) for the two outputs; ``weights`` has shape (n_neurons, 2)."""
    out1 = 0.0
    out2 = 0.0
    for j in range(phi.shape[0]):
        out1 += weights[j, 0] * phi[j]
        out2 += weights[j, 1] * phi[j]
    return out1, out2


@njit(cache=True, error_model="numpy", inline="always")
def rbf_update(
    weights: np.ndarray, phi: np.ndarray, r1: float, r2: float, learning_rate: float, dt: float
) -> None:
    """One explicit-Euler step of Ŵ̇ = +Γ_W·φ·r_qᵀ (eq. 65 with the corrected sign)."""
    gain = learning_rate * dt
    for j in range(phi.shape[0]):
        weights[j, 0] += gain * phi[j] * r1
        weights[j, 1] += gain * phi[j] * r2


@njit(cache=True, error_model="numpy", inline="always")
def rbf_outputs(weights: np.ndarray, phi: np.ndarray, out: np.ndarray) -> None:
    """Ŵᵀφ (eq. 4) for any number of outputs, added into ``out`` (n-joint arms)."""
    for k in range(weights.shape[1]):
        s = 0.0
        for j in range(phi.shape[0]):
            s += weights[j, k] * phi[j]
        out[k] += s


@njit(cache=True, error_model="numpy", inline="always")
def rbf_update_outputs(
    weights: np.ndarray, phi: np.ndarray, r: np.ndarray, learning_rate: float, dt: float
) -> None:
    """One explicit-Euler step of Ŵ̇ = +Γ_W·φ·r_qᵀ (eq. 65, corrected sign) for any number of
    outputs (n-joint arms)."""
    gain = learning_rate * dt
    for j in range(phi.shape[0]):
        for k in range(weights.shape[1]):
            weights[j, k] += gain * phi[j] * r[k]
