"""Names vulture cannot see used (read with `vulture ... .ci/vulture_whitelist.py`; never imported).

vulture (run by .ci/run) reports a name no code refers to. It reads the packages together with
tests/, benchmarks/ and examples/, so a reference implementation a test compares the fast kernel
against, or a method only a benchmark calls, counts as used. What is left below is used in a way
a static reader cannot follow; each entry says how. A name dead for real is deleted, not listed
(the one exception, the last section, waits for another branch's merge). vulture matches names,
not owners: an entry covers every attribute of that name, so keep the names here specific.
"""

from vulture.whitelist_utils import Whitelist

_ = Whitelist()

# -- ctypes: fields of a C struct, read by the FMU through the pointer ------------------------------
# fmi2CallbackFunctions handed to fmi2Instantiate (cosim/master.py, tests/conftest.py): the FMU
# calls these through the struct; `_callbacks` keeps the struct and its CFUNCTYPEs alive for as
# long as the FMU instance may call them (ctypes frees what Python no longer references).
_.logger
_.allocateMemory
_.freeMemory
_._callbacks

# -- attributes set on library objects that the library reads --------------------------------------
_.compress_type  # zipfile.ZipInfo: ZipFile.writestr reads it (cosim/system.py)
_.external_attr  # zipfile.ZipInfo: the file mode ZipFile.writestr stores (cosim/system.py)
_.formatter_class  # argparse.ArgumentParser: read when it formats --help (robust_cli/cmd_verify.py)
_.random_state  # nevergrad Parameter: the optimiser draws from it (verify/methods.py, verify/motion.py)
_.fnumber  # PyMUST param: read by pymust.dasmtx (benchmarks/bench_imaging.py)
_.TXapodization  # PyMUST param: read by pymust.simus
_.useVirtualSource  # PyMUST param: read by pymust.txdelay/simus

# -- names pytest reads from a test module ------------------------------------------------------
_.pytestmark  # module-level marks (the `slow` marker of whole files)

# -- read by getattr from a list of names -------------------------------------------------------
_.results_npz  # RunFolder property, removed by name from verify/evaluate.py's BULKY_FILES

# -- methods a library calls by name -----------------------------------------------------------------
_.handle_starttag  # html.parser.HTMLParser callbacks (tests/test_end_to_end.py, tests/test_reports.py)
_.handle_endtag
_.handle_data

# -- arguments a signature must have ---------------------------------------------------------------
_.mtime_ns  # functools.lru_cache key: a rebuilt/edited file must miss the cache (cosim/scenarios.py, cosim/system.py)
_.tolerance  # fmi2SetupExperiment's signature, mirrored by the test harness (tests/conftest.py)
_.pid_  # distributed's scheduler plugin hook signature (tests/test_faults.py)

# -- fields of returned results, read by the callers of a public function or by asdict/__dict__ -----
_.eigenvalues  # analysis.damping.AxisModes: the assigned pairs, for callers (all_eigenvalues is the rest)
_.q_eq  # analysis.loop.LoopModel: the equilibrium the loop was linearised about
_.penetration_eq_m  # analysis.loop.LoopModel: ditto, the tissue's penetration there
_.std_N  # analysis.moving.MovingPrediction: written by as_dict() over __dict__ (analysis.json)
_.gain_N_per_m  # ditto
_.phase_deg  # ditto (read by analysis/plots.py from the dict)
_.z_bottom_m  # robust_core.scene.mesh_surface.MeshHeightField: the height given to nodes off the mesh
_.plane_normal  # robust_core.scene.planning.ScanPath: the fitted plane's normal, for callers
_.warning_kinds  # robust_cli.pipeline.PipelineResult: metrics.json's warning_kinds, for Python callers
_.p_violation_lower  # verify.api.RequirementResult: the public result of `verify.verify()`
_.worst_rho  # ditto
_.counterexample  # ditto
_.sobol_total  # ditto
_.coefficient_of_variation  # verify.rare.RareEventResult: written by dataclasses.asdict to verdict.json
_.levels  # ditto
_.interval  # ditto

# -- FMU parameters: read by models/variables.py over dataclasses.fields() and their metadata ------
# (each is written into the FMU's start values by name; the Python side never reads it directly)
_.ik_damping
_.hunt_crossley_alpha_s_per_m
_.friction_velocity_m_per_s
_.friction_link_side
_.joint_limits
_.force_estimate
_.torque_sensor_noise_Nm
_.torque_sensor_bias_Nm
_.torque_sensor_resolution_Nm
_.tool_com_error_m
_.force_offset_removed
_.motion_phase_rad  # also set by its dotted key "contact.motion_phase_rad" (cosim/studies.py, scenario files)

# -- ultrasound tissue table: read by name through _lut("...") (robust_core/imaging/ultrasound.py) --
_.echogenicity
_.impedance_MRayl
_.attenuation_dB_per_cm_MHz
_.speed_m_per_s

# -- the standard's conditions quoted beside the state table they annotate (tests/test_fmu_state_table.py)
_.CONDITIONS_2
_.CONDITIONS_3
