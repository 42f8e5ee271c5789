"""Robot step placement (paper section ``stepplacement``) and the swing-foot profile.

Sagittal, robot units; the robot DCM is measured from its current stance foot. Each law has an
``*_unchecked`` twin, as in :mod:`telelocomotion.lipm`.
"""

from __future__ import annotations

import math

from telelocomotion._validate import finite, nonnegative, positive

__all__ = [
    "step_length",
    "step_length_closed_loop",
    "step_length_closed_loop_unchecked",
    "step_length_unchecked",
    "swing_blend",
    "swing_blend_unchecked",
]


def step_length(xi_r_minus_m: float, xi_ref_plus_m: float, h_r_m: float, h_h_m: float) -> float:
    """``l = xi_R- - xi_HW+ (h_R / h_H)``, m (``steplengtheq``).

    The step that makes the reset ``x+ = x- - l`` (``discretemap``) satisfy
    ``xi_R+/h_R = xi_HW+/h_H`` (``dynsimkinconstbegofstep``).
    """
    finite("xi_r_minus_m", xi_r_minus_m)
    finite("xi_ref_plus_m", xi_ref_plus_m)
    positive("h_r_m", h_r_m)
    positive("h_h_m", h_h_m)
    return step_length_unchecked(xi_r_minus_m, xi_ref_plus_m, h_r_m, h_h_m)


def step_length_unchecked(
    xi_r_minus_m: float, xi_ref_plus_m: float, h_r_m: float, h_h_m: float
) -> float:
    """:func:`step_length` without argument checks."""
    return xi_r_minus_m - xi_ref_plus_m * (h_r_m / h_h_m)


def step_length_closed_loop(
    xi_r_m: float,
    xi_ref_plus_m: float,
    h_r_m: float,
    h_h_m: float,
    v_r_mps: float,
    t_dsp_s: float,
    max_step_m: float,
) -> float:
    """``l_cl = xi_R - xi_HW+ (h_R/h_H) + xdot_R T_DSP``, saturated to ``|l| <= max``, m.

    ``steplengtheqfinal``: ``steplengtheq`` evaluated continuously through the swing plus the
    feedforward for the CoM travel during the assumed double support ``T_DSP`` (as in H-LIP).
    Lab saturation for Tello: 0.5 m.
    """
    finite("v_r_mps", v_r_mps)
    nonnegative("t_dsp_s", t_dsp_s)
    positive("max_step_m", max_step_m)
    step_length(xi_r_m, xi_ref_plus_m, h_r_m, h_h_m)  # checks the rest
    return step_length_closed_loop_unchecked(
        xi_r_m, xi_ref_plus_m, h_r_m, h_h_m, v_r_mps, t_dsp_s, max_step_m
    )


def step_length_closed_loop_unchecked(
    xi_r_m: float,
    xi_ref_plus_m: float,
    h_r_m: float,
    h_h_m: float,
    v_r_mps: float,
    t_dsp_s: float,
    max_step_m: float,
) -> float:
    """:func:`step_length_closed_loop` without argument checks."""
    ell = step_length_unchecked(xi_r_m, xi_ref_plus_m, h_r_m, h_h_m) + v_r_mps * t_dsp_s
    return min(max_step_m, max(-max_step_m, ell))


def swing_blend(x0_m: float, xf_m: float, phase: float) -> float:
    """Swing-foot forward position: ``((1 + cos(pi s)) x0 + (1 - cos(pi s)) xf) / 2`` (eq. md §5).

    ``phase`` is ``s = t_swing / T_s``, clipped to [0, 1] (the target is held after ``s = 1``).
    Zero velocity at both ends; frame of ``x0_m``/``xf_m``.
    """
    finite("x0_m", x0_m)
    finite("xf_m", xf_m)
    finite("phase", phase)
    return swing_blend_unchecked(x0_m, xf_m, phase)


def swing_blend_unchecked(x0_m: float, xf_m: float, phase: float) -> float:
    """:func:`swing_blend` without argument checks."""
    s = min(1.0, max(0.0, phase))
    c = math.cos(math.pi * s)
    return 0.5 * ((1.0 + c) * x0_m + (1.0 - c) * xf_m)
