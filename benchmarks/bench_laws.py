"""Time the laws one 1 kHz tick needs: reference, both bilateral laws, step length.

Usage: ``python benchmarks/bench_laws.py``. Prints median and p99 in microseconds for the checked
laws (what a user calls) and their unchecked twins (what the controller calls), and the ratio
to a baseline workload timed in the same process, since absolute figures on a shared machine
are noisy. Target (issue 2): under 10 us at the median in CPython.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from _timing import baseline, per_call_us, summary
from telelocomotion import HUMAN, TELLO, bilateral, lipm, reference, step_placement

H, R = HUMAN, TELLO
MH, WH, HH, GH = H.mass_kg, H.omega, H.com_height_m, H.weight_n
MR, WR, HR, GR = R.mass_kg, R.omega, R.com_height_m, R.weight_n
KX = KY = 5.0 * GR


def tick_checked() -> tuple[float, ...]:
    xi_h = reference.dcm_surrogate(lipm.dcm(0.04, 0.1, WH), 0.04, 0.05, 1.0)
    t_eff = reference.effective_step_time(0.25, 0.12)
    x, v, xi, x_plus = reference.reference_at(xi_h, WH, t_eff, 0.12)
    xi_plus = reference.beginning_of_step_dcm(xi_h, WH, t_eff)
    xi_r = lipm.dcm(0.01, 0.05, WR)
    f_ff = bilateral.robot_feedforward(lipm.contact_force(MH, WH, x, 0.0), GR, GH)
    f_fb = bilateral.robot_feedback(xi, HH, xi_r, HR, KX)
    p_x = lipm.cop_for_force(0.01, f_ff + f_fb, MR, WR)
    f_hx = bilateral.hmi_force(0.05, HR, WR, v, HH, WH, GH, GR, 0.0)
    f_s = bilateral.virtual_spring(MH, WH, x_plus)
    f_yh = lipm.contact_force(MH, WH, 0.02, 0.09)
    f_y = bilateral.frontal_robot_force(
        f_yh, lipm.dcm(0.02, 0.1, WH), HH, lipm.dcm(0.01, 0.04, WR), HR, KY, GR, GH
    )
    p_y = lipm.cop_for_force(0.01, f_y, MR, WR)
    f_hy = bilateral.hmi_force(0.04, HR, WR, 0.1, HH, WH, GH, GR, 0.0)
    ell = step_placement.step_length_closed_loop(xi_r, xi_plus, HR, HH, 0.05, 0.07, 0.5)
    return p_x, p_y, f_hx, f_s, f_hy, ell


def tick_unchecked() -> tuple[float, ...]:
    xi_h = reference.dcm_surrogate_unchecked(lipm.dcm_unchecked(0.04, 0.1, WH), 0.04, 0.05, 1.0)
    t_eff = max(0.25, 0.12)
    x, v, xi, x_plus = reference.reference_at_unchecked(xi_h, WH, t_eff, 0.12)
    xi_plus = reference.beginning_of_step_dcm_unchecked(xi_h, WH, t_eff)
    xi_r = lipm.dcm_unchecked(0.01, 0.05, WR)
    f_ff = bilateral.robot_feedforward_unchecked(
        lipm.contact_force_unchecked(MH, WH, x, 0.0), GR, GH
    )
    f_fb = bilateral.robot_feedback_unchecked(xi, HH, xi_r, HR, KX)
    p_x = lipm.cop_for_force_unchecked(0.01, f_ff + f_fb, MR, WR)
    f_hx = bilateral.hmi_force_unchecked(0.05, HR, WR, v, HH, WH, GH, GR, 0.0)
    f_s = bilateral.virtual_spring_unchecked(MH, WH, x_plus)
    f_yh = lipm.contact_force_unchecked(MH, WH, 0.02, 0.09)
    f_y = bilateral.frontal_robot_force_unchecked(
        f_yh, lipm.dcm_unchecked(0.02, 0.1, WH), HH, lipm.dcm_unchecked(0.01, 0.04, WR), HR, KY,
        GR, GH,
    )  # fmt: skip
    p_y = lipm.cop_for_force_unchecked(0.01, f_y, MR, WR)
    f_hy = bilateral.hmi_force_unchecked(0.04, HR, WR, 0.1, HH, WH, GH, GR, 0.0)
    ell = step_placement.step_length_closed_loop_unchecked(xi_r, xi_plus, HR, HH, 0.05, 0.07, 0.5)
    return p_x, p_y, f_hx, f_s, f_hy, ell


def main() -> None:
    assert tick_checked() == tick_unchecked()  # the same laws
    base_med, _ = summary(per_call_us(baseline(), calls=2000))
    print(f"{'workload':<34}{'median us':>10}{'p99 us':>10}{'x baseline':>12}")
    print(f"{'baseline (10 float ops, 1 call)':<34}{base_med:>10.3f}{'':>10}{1.0:>12.1f}")
    for name, fn in (("laws of one tick, checked", tick_checked),
                     ("laws of one tick, unchecked twins", tick_unchecked)):  # fmt: skip
        med, p99 = summary(per_call_us(fn))
        print(f"{name:<34}{med:>10.2f}{p99:>10.2f}{med / base_med:>12.1f}")
    print("target: median < 10 us (issue 2)")


if __name__ == "__main__":
    main()
