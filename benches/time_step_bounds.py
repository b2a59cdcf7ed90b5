"""Which bound sets the mechanical time step of each case of a run or a sweep, from its results.json.
time_step: Auto(fraction) takes the smaller of fraction * T_R (the Rayleigh time, independent of
speed) and half the contact stability bound at the reference impact speed v_ref (the only part a
speed-following adaptive step could raise). Prints both, which one sets the step and by how much
the other lies above it.
Usage: python3 benches/time_step_bounds.py OUT_DIR   (a run's or a sweep's output folder)"""
import glob
import json
import os
import sys

out = sys.argv[1]
files = sorted(glob.glob(os.path.join(out, "case_*", "results.json"))) or [os.path.join(out, "results.json")]
print("case        step [s]    T_R [s]      0.5*stable(v_ref)  v_ref [m/s]  set by")
for f in files:
    ts = json.load(open(f))["time_step"]
    step, rayleigh, half_stable = ts["time_step_s"], ts["rayleigh_time_s"], 0.5 * ts["stable_step_s"]
    if step < half_stable:
        by = f"Rayleigh fraction {step / rayleigh:.3g} (the contact bound {half_stable / step:.2f}x above)"
    else:
        by = f"contact bound (a Rayleigh fraction below {step / rayleigh:.3g} would set it)"
    name = os.path.basename(os.path.dirname(f)) if "case_" in f else os.path.basename(out.rstrip("/"))
    print(f"{name:10s}  {step:.4e}  {rayleigh:.4e}   {half_stable:.4e}         {ts['reference_speed_m_per_s']:.3f}        {by}")
