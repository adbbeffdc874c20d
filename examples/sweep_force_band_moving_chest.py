"""Example sweep: the contact-force band over Kz x δz on the moving chest (Fig. 9's scan).

Copy and edit. Run from the repository root:  python examples/sweep_force_band_moving_chest.py
The table is out/sweep_moving_chest_kz_dz/sweep.csv, the heat maps in report.html / report.pdf.
A rerun skips the points already finished.
"""

from cosim.sweep import SweepAxis, run_sweep
from reports.sweep_report import write_sweep_report

OUT = "out/sweep_moving_chest_kz_dz"

axes = [
    SweepAxis("impedance.Kz", (50.0, 100.0, 200.0, 400.0)),  # N/m, eq. (7)
    SweepAxis("motion.delta_z_m", (0.02, 0.04, 0.08, 0.12)),  # m, the offset of eq. (9)
]
result = run_sweep("moving-chest", axes, OUT, workers=2)
print(
    f"{result.n_run} points run, {result.n_skipped} skipped, {result.n_failed} failed "
    f"in {result.wall_time_s:.0f} s -> {result.table_path}"
)
for path in write_sweep_report(OUT):
    print(path)
