"""Example sweep: tissue stiffness x registration error on the static neck (Fig. 8's settings).

Shows how the steady force of eq. (9), F = Kz k_t (δz - e)/(Kz + k_t), and contact survive a
softer or stiffer body and a surface registered too high or too low. Run from the repository
root:  python examples/sweep_tissue_registration_static_neck.py
"""

from cosim.sweep import SweepAxis, run_sweep
from reports.sweep_report import write_sweep_report

OUT = "out/sweep_static_neck_kt_e"

axes = [
    SweepAxis("contact.tissue_stiffness_N_per_m", (300.0, 600.0, 1200.0, 2400.0)),
    SweepAxis("contact.registration_error_m", (-0.010, -0.005, 0.0, 0.005, 0.010)),
]
result = run_sweep("static-neck", axes, OUT, workers=2)
print(
    f"{result.n_run} points run, {result.n_skipped} skipped, {result.n_failed} failed "
    f"in {result.wall_time_s:.0f} s -> {result.table_path}"
)
for path in write_sweep_report(OUT):
    print(path)
