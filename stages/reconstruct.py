"""The imaging stage of a run folder (``robust reconstruct``): B-mode images of the scan record,
reconstruction, segmentation and their files (Section II.D, Figs. 5, 6, 10).

The algorithms are robust_core.imaging; this module only chains them and writes the run folder.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from robust_core.imaging.reconstruction import (
    CLOUD_STRIDE,
    VOXEL_SPACING_M,
    ReconstructionError,
    label_volume,
    reconstruct_volume,
    surface_cloud,
    us_point_cloud,
    write_mask_nrrd,
    write_multimodal,
    write_us_cloud,
    write_volume_nrrd,
    zero_columns,
)
from robust_core.imaging.segmentation import CLASS_RGB, jugular_iou, segment_improved, segment_paper
from robust_core.imaging.ultrasound import PRESETS, BModeSimulator, frame_phantoms, get_settings, simulate_record
from robust_core.io.atomic import atomic_write_bytes, atomic_write_text
from robust_core.io.pointcloud import write_ply
from robust_core.io.record import ScanRecord
from robust_core.io.run_folder import RunFolder
from robust_core.paper_values import PAPER
from robust_core.params import ImageParams
from robust_core.scene.phantom import LABELS
from robust_core.scene.sweeps import phantom_by_name

__all__ = ["reconstruct_run"]


def _png(path: Path, img: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img[..., ::-1]) if img.ndim == 3 else img)
    if not ok:
        raise ReconstructionError(f"{path}: PNG encoding failed")
    atomic_write_bytes(path, buf.tobytes())


def _camera_seed(rf: RunFolder) -> int:
    """The run's camera.noise_seed (params.json), 0 for a folder written before it existed."""
    try:
        return int(json.loads(rf.params.read_text()).get("camera", {}).get("noise_seed", 0))
    except (OSError, ValueError, TypeError, AttributeError):
        return 0


def _run_scenario(rf: RunFolder):
    """The scenario of the scan in this folder when it has a label-volume anatomy (metrics.json's
    ``scenario_source``, cosim.scenarios), else None: the record's phantom is the anatomy."""
    from cosim.scenarios import resolve_scenario

    try:
        source = json.loads(rf.metrics.read_text()).get("scenario_source")
    except (OSError, ValueError, AttributeError):
        return None
    if not source:
        return None
    sc = resolve_scenario(source)
    return sc if sc.anatomy_spec is not None else None


def _surface_for(rec, phantom, us_points, camera_seed: int = 0, scenario=None):
    """Skin cloud for Fig. 5(c): the camera capture the path was planned on (camera.noise_seed)
    for the default phantom or a scenario's own surface, cropped to the US data's footprint +
    20 mm; a height-field sampling for the gelatin block."""
    lo = us_points[:, :2].min(axis=0) - 0.02
    hi = us_points[:, :2].max(axis=0) + 0.02
    if scenario is not None:
        from cosim.scenarios import scenario_cloud

        pts, _ = scenario_cloud(scenario, seed=camera_seed)
        keep = np.all((pts[:, :2] >= lo) & (pts[:, :2] <= hi), axis=1)
        if keep.any():
            from robust_core.scene.camera import _SKIN_RGB

            return pts[keep], np.tile(_SKIN_RGB.astype(np.uint8), (int(keep.sum()), 1)), "camera"
    elif rec.phantom == "default":
        from robust_core.scene.camera import default_capture

        cap = default_capture(seed=camera_seed)  # cached per process and seed
        keep = np.all((cap.points_B[:, :2] >= lo) & (cap.points_B[:, :2] <= hi), axis=1)
        if keep.any():
            return cap.points_B[keep], cap.colors[keep], "camera"
    pts, col = surface_cloud(
        phantom, (lo[0], hi[0]), (lo[1], hi[1]), body_offset_z_m=float(np.median(rec.frame_body_offset_z_m))
    )
    return pts, col, "height field"


def _push_summary(rec, phantom, image: ImageParams) -> dict:
    """The tissue push (BModeSimulator.tissue_push) over the frames in contact: the volume and
    the label volume show the anatomy where the probe pushed it, this far below the phantom's
    rest geometry (robust_core.scene.phantom)."""
    sim = BModeSimulator(phantom, "setting1", image)
    contact = rec.column_contact(image.n_columns)
    per = []
    for k in range(rec.n_frames):
        if contact[k].any():
            p = sim.tissue_push(rec.frame_T_B_U[k], float(rec.frame_body_offset_z_m[k]))
            if p is not None:
                per.append(float(np.mean(p[contact[k]])))
    if not per:
        return {"tissue_push_mm_median": 0.0, "tissue_push_mm_max": 0.0}
    return {"tissue_push_mm_median": float(np.median(per)) * 1e3, "tissue_push_mm_max": float(np.max(per)) * 1e3}


_SHARED: dict = {}
"""The record, phantom and image parameters of the running reconstruct_run: its forked workers
inherit them instead of receiving them pickled."""


def _worker_count(workers: int, n_jobs: int) -> int:
    """Forked workers for ``n_jobs`` image jobs: none in a daemonic process (a sweep's worker
    may not have children) or when asked for at most one process."""
    import multiprocessing

    if int(workers) <= 1 or n_jobs == 0 or multiprocessing.current_process().daemon:
        return 0
    return min(int(workers), n_jobs)


def _images_and_segmentation(
    rec, phantom, image: ImageParams, name: str, compress_jugular: bool, *, improved: bool, bar: bool = False, step=None
):
    """One image job: the images of ``name`` (jugular compressed or not), the paper's
    segmentation, with ``improved`` the improved one too; returns (images, labels, paper
    segmentation, result dict, timings)."""
    t0 = time.perf_counter()
    pbar = None
    if bar:
        from tqdm import tqdm

        pbar = tqdm(total=rec.n_frames, unit="frame", leave=False, desc=name)
    try:
        imgs, labs = simulate_record(
            rec,
            name,
            phantom,
            image,
            with_labels=True,
            compress_jugular=compress_jugular,
            progress=None if pbar is None else (lambda k: pbar.update(k + 1 - pbar.n)),
        )
    finally:
        if pbar is not None:
            pbar.close()
    t_img = time.perf_counter() - t0
    if step is not None:
        step(f"segmentation, {name}")
    t0 = time.perf_counter()
    seg = segment_paper(imgs, rec.frame_T_B_F, rec.T_F_U, image, keep_filtered=improved)
    t_seg = time.perf_counter() - t0
    s = get_settings(name)
    has_jugular = bool((labs == LABELS["jugular_lumen"]).any())
    r_paper = jugular_iou(seg.classes, labs) if has_jugular else None
    res = {
        "frequency_MHz": s.frequency_MHz,
        "dynamic_range_dB": s.dynamic_range_dB,
        "gain_dB": s.gain_dB,
        "iou_jugular": r_paper["iou"] if r_paper else None,
    }
    if improved:
        impr = segment_improved(imgs, rec.frame_T_B_F, rec.T_F_U, image, dynamic_range_dB=s.dynamic_range_dB, paper=seg)
        r_impr = jugular_iou(impr.classes, labs) if has_jugular else None
        res.update(
            {
                "iou_jugular_mean_per_frame": r_paper["iou_mean_per_frame"] if r_paper else None,
                "iou_jugular_improved": r_impr["iou"] if r_impr else None,
                "n_frames_evaluated": r_paper["n_frames_evaluated"] if r_paper else 0,
                "centroid_grey": (seg.centroids[:, 3:].mean(axis=1) * 255).round(1).tolist(),
            }
        )
    return imgs, labs, seg, res, {"images_s": t_img, "segmentation_s": t_seg}


def _push_job() -> dict:
    """_push_summary in a forked worker, after its image jobs."""
    return _push_summary(_SHARED["rec"], _SHARED["phantom"], _SHARED["image"])


def _job(name: str, compress_jugular: bool, improved: bool):
    """An image job in a forked worker: only the small results travel back."""
    _, _, _, res, t = _images_and_segmentation(
        _SHARED["rec"], _SHARED["phantom"], _SHARED["image"], name, compress_jugular, improved=improved
    )
    return res, t


def _clouds_and_pictures(rf, rec, phantom, image, imgs, zc, labs, seg, vol, cloud_stride, ply, step):
    """The point clouds (PLY unless not ``ply``) and the PNGs of the imaging stage (``zc``: the
    images' zero columns); returns the US cloud, the surface cloud, its source and the example
    frames."""
    pts, val = us_point_cloud(imgs, rec.frame_T_B_F, rec.T_F_U, image, stride=cloud_stride)
    step("point clouds" if ply else "point clouds (not written: no PLY)")
    if ply:
        write_us_cloud(rf.us_cloud, pts, val)
    if len(pts):
        sp, sc, source = _surface_for(rec, phantom, pts, _camera_seed(rf), _run_scenario(rf))
    else:
        sp, sc, source = np.zeros((0, 3)), np.zeros((0, 3), np.uint8), "none"
    if ply:
        write_multimodal(rf.multimodal, sp, sc, pts, val)
    # the segmented cloud, in the pixel order of us_point_cloud
    rows = np.arange(0, image.n_rows, cloud_stride)
    cls = []
    for k in range(rec.n_frames):
        cols = np.zeros(image.n_columns, dtype=bool)
        cols[::cloud_stride] = True
        cols &= ~zc[k]
        if cols.any():
            cls.append(seg.classes[k][rows][:, cols].ravel())
    cls = np.concatenate(cls) if cls else np.zeros(0, dtype=np.int8)
    if ply:
        write_ply(rf.segmentation_ply, pts, CLASS_RGB[np.clip(cls, 0, 2)])
    # example frames: B-mode | EPF | classes | truth
    rf.images_dir.mkdir(parents=True, exist_ok=True)
    # four frames spread over those with the face on the skin (the approach has none: all zero)
    touching = np.nonzero(~zc.all(axis=1))[0]
    pool = touching if touching.size else np.arange(rec.n_frames)
    examples = sorted({int(pool[i]) for i in np.linspace(0, pool.size - 1, 4).round().astype(int)})
    for k in examples:
        grey = np.repeat(imgs[k][..., None], 3, axis=2)
        epf_rgb = np.repeat(seg.filtered[k][..., None], 3, axis=2)
        cl = np.where(seg.classes[k][..., None] >= 0, CLASS_RGB[np.clip(seg.classes[k], 0, 2)], 0).astype(np.uint8)
        truth = np.zeros_like(grey)
        truth[labs[k] == LABELS["jugular_lumen"]] = CLASS_RGB[0]
        truth[labs[k] == LABELS["jugular_wall"]] = CLASS_RGB[1]
        sep = np.full((image.n_rows, 4, 3), 255, np.uint8)
        composite = np.hstack([grey, sep, epf_rgb, sep, cl, sep, truth])
        _png(rf.image_frame(k), composite)
        if k in examples[1:3]:
            _png(rf.segmentation_frame(k), composite)
    # volume cross-sections (Fig. 5b / 6c): x-z at mid y, y-z at mid x, z up
    xz = vol.data[:, vol.data.shape[1] // 2, :].T[::-1]
    yz = vol.data[vol.data.shape[0] // 2, :, :].T[::-1]
    h = max(xz.shape[0], yz.shape[0])
    pad = lambda a: np.pad(a, ((0, h - a.shape[0]), (0, 4)), constant_values=255)
    _png(rf.volume_slices_png, np.hstack([pad(xz), pad(yz)]))
    return pts, sp, source, examples


def _volume_and_files(rf, rec, phantom, image, imgs, labs, seg, spacing_m, cloud_stride, ply, step):
    """The volume of the first setting's images and every file of the stage but
    segmentation.json; returns what the summary reports of them."""
    zc = zero_columns(imgs)
    t0 = time.perf_counter()
    step("volume")
    vol = reconstruct_volume(imgs, rec.frame_T_B_F, rec.T_F_U, spacing_m=spacing_m, image=image)
    t_volume = time.perf_counter() - t0
    # the NRRDs' gzip (zlib releases the GIL) in threads, beside the clouds and pictures below
    from concurrent.futures import ThreadPoolExecutor

    io = ThreadPoolExecutor(3)
    try:
        writes = [
            io.submit(write_volume_nrrd, rf.volume, vol),
            io.submit(write_mask_nrrd, rf.volume_mask, vol, vol.filled),
        ]
        writes.append(
            io.submit(
                write_mask_nrrd, rf.volume_labels, vol, label_volume(labs, vol, rec.frame_T_B_F, rec.T_F_U, imgs, image)
            )
        )
        pts, sp, source, examples = _clouds_and_pictures(
            rf, rec, phantom, image, imgs, zc, labs, seg, vol, cloud_stride, ply, step
        )
        for w in writes:
            w.result()
    finally:
        io.shutdown(wait=True)
    return vol, zc, pts, sp, source, examples, t_volume


def reconstruct_run(
    run_dir: str | os.PathLike,
    setting: str = "setting1",
    spacing_m: float = VOXEL_SPACING_M,
    cloud_stride: int = CLOUD_STRIDE,
    image: ImageParams = ImageParams(),
    *,
    ply: bool = True,
    progress: bool = False,
    rigid_all_settings: bool = False,
    compress_jugular: bool = False,
    workers: int = 1,
) -> dict:
    """The imaging stage of a run folder (what ``robust reconstruct`` does): read
    ``run_dir/record.npz``; form the images with ``setting`` ('setting1'..'setting3', or 'all' for
    the three of Fig. 10, volume and clouds then from setting1); write volume.nrrd,
    volume_mask.nrrd, volume_labels.nrrd, us_cloud.ply, multimodal.ply, segmentation.ply,
    segmentation.json, images/*.png and two segmentation_frame_*.png; return the
    segmentation.json summary. ``ply=False`` skips the three
    PLY clouds (most of a run folder's disk); ``progress`` shows a bar per setting's images and
    a line per step on stderr.

    ``compress_jugular``: whether the images show the jugular collapsed under the recorded contact
    force (robust_core.imaging.ultrasound.frame_phantoms, Shapiro's tube law with a living vein's
    pressure). Off by default because the paper's experiments scanned an anthropomorphic US
    phantom, whose vessels are fluid channels in gel that stay open at scan forces; on, the
    images are those of a living neck. Whichever is chosen, when a living vein would collapse
    under this record the IoU of the other case is computed as well (the images formed again)
    for the first setting, or for every setting with ``rigid_all_settings``.

    ``workers``: processes forming the other image jobs (the other settings, the other jugular
    case) while this one forms the first setting's (forked; 1 = all here, one after the other).
    The results are the same either way: each job is deterministic."""
    out = Path(run_dir)
    rf = RunFolder(out)
    names, rec, phantom = _check_and_load(rf, setting, spacing_m, cloud_stride)
    t_start = time.perf_counter()

    def step(msg: str) -> None:
        if progress:
            print(f"[reconstruct {time.perf_counter() - t_start:6.1f} s] {msg}", file=sys.stderr, flush=True)

    _, alpha = frame_phantoms(rec, phantom, image, compress_jugular=True)
    would_collapse = bool((alpha < 1.0).any())  # a living vein, under this record's forces
    # (setting, jugular compressed, improved segmentation too): the first is formed here, since
    # its images go on to the volume; the others in forked workers meanwhile
    jobs = [(n, compress_jugular, True) for n in names]
    jobs += [(n, not compress_jugular, False) for n in (names if rigid_all_settings else names[:1]) if would_collapse]
    done, seg, push, files = _run_jobs(
        rf, rec, phantom, image, jobs, workers, spacing_m, cloud_stride, ply, progress, step
    )
    results, timings = _results_and_timings(names, done, compress_jugular)
    jugular = (compress_jugular, would_collapse, alpha)
    summary = _summary(rf, rec, names[0], results, timings, seg, push, files, jugular, spacing_m, cloud_stride, ply)
    atomic_write_text(rf.segmentation, json.dumps(summary, indent=2))
    return summary


def _check_and_load(rf, setting, spacing_m, cloud_stride):
    """The arguments checked, then the record and its phantom: returns (setting names, record,
    phantom)."""
    if not (np.isfinite(spacing_m) and spacing_m > 0):
        raise ReconstructionError(f"voxel spacing must be > 0, got {spacing_m!r} m")
    if int(cloud_stride) < 1:
        raise ReconstructionError(f"cloud stride must be >= 1, got {cloud_stride}")
    names = list(PRESETS) if setting == "all" else [setting]
    for n in names:
        get_settings(n)
    rec = ScanRecord.load(rf.root)
    scenario = _run_scenario(rf)  # a scan over a user's label volume images that anatomy
    if scenario is not None:
        from cosim.scenarios import scenario_phantom

        phantom = scenario_phantom(scenario)
    else:
        phantom = phantom_by_name(rec.phantom)
    return names, rec, phantom


def _run_jobs(rf, rec, phantom, image, jobs, workers, spacing_m, cloud_stride, ply, progress, step):
    """Every image job of ``jobs`` (the first here, the others in forked workers meanwhile) and
    the volume and files from the first: returns (job results, first segmentation, push summary,
    what _volume_and_files returns)."""
    compress_jugular = jobs[0][1]
    other = "without" if compress_jugular else "with"
    n_workers = _worker_count(workers, len(jobs) - 1)
    done: dict[tuple[str, bool], tuple[dict, dict]] = {}
    pool = None
    try:
        if n_workers:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            _SHARED.update(rec=rec, phantom=phantom, image=image)
            pool = ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("fork"))
            futures = {(n, c): pool.submit(_job, n, c, i) for n, c, i in jobs[1:]}
            push = pool.submit(_push_job)
            step(f"{len(futures)} more image job(s) in {n_workers} worker process(es)")
        name = jobs[0][0]
        step(f"B-mode images of {rec.n_frames} frames, {name}")
        imgs, labs, seg, res, t = _images_and_segmentation(
            rec, phantom, image, name, compress_jugular, improved=True, bar=progress, step=step
        )
        done[(name, compress_jugular)] = (res, t)
        # the volume and the files need only these images: made while the workers go on
        files = _volume_and_files(rf, rec, phantom, image, imgs, labs, seg, spacing_m, cloud_stride, ply, step)
        for n, c, i in jobs[1:]:
            what = f"{n}" + ("" if c == compress_jugular else f", {other} the jugular's compression")
            if pool is not None:
                step(f"waiting for the images and segmentation, {what}")
                done[(n, c)] = futures[(n, c)].result()
            else:
                step(f"images and segmentation, {what}")
                done[(n, c)] = _images_and_segmentation(rec, phantom, image, n, c, improved=i)[3:]
        push = push.result() if pool is not None else _push_summary(rec, phantom, image)
    except BaseException:
        if pool is not None:  # the workers' jobs are of no use now: stop the processes started here
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        _SHARED.clear()
    return done, seg, push, files


def _results_and_timings(names, done, compress_jugular):
    """Per setting its segmentation results (with the other jugular case's IoU where formed) and
    the image and segmentation times (s)."""
    other = "without" if compress_jugular else "with"
    timings: dict[str, float] = {}
    results: dict[str, dict] = {}
    for n in names:
        res, t = done[(n, compress_jugular)]
        timings[f"images_{n}_s"], timings[f"segmentation_{n}_s"] = t["images_s"], t["segmentation_s"]
        results[n] = dict(res)
        if (n, not compress_jugular) in done:
            res_o, t_o = done[(n, not compress_jugular)]
            results[n][f"iou_jugular_{other}_compression"] = res_o["iou_jugular"]
            timings[f"{other}_compression_{n}_s"] = t_o["images_s"] + t_o["segmentation_s"]
    return results, timings


def _summary(rf, rec, name, results, timings, seg, push, files, jugular, spacing_m, cloud_stride, ply) -> dict:
    """segmentation.json's summary: ``name`` is the setting the volume and clouds are from,
    ``files`` what _volume_and_files returned, ``jugular`` (compressed in the images, would
    collapse in a living neck, area fraction per frame)."""
    vol, zc, pts, sp, source, examples, t_volume = files
    compress_jugular, would_collapse, alpha = jugular
    timings["volume_s"] = t_volume
    main = results[name]
    summary = {
        "setting": name,
        "iou_jugular": main["iou_jugular"],
        "iou_jugular_improved": main["iou_jugular_improved"],
        "iou_jugular_best": max(
            (r["iou_jugular"] for r in results.values() if r["iou_jugular"] is not None), default=None
        ),
        "paper_best_iou_jugular": PAPER["best_jugular_iou"].value,
        "settings": results,
        "n_frames": rec.n_frames,
        "n_points": int(seg.n_points),
        "zero_columns_dropped": int(zc.sum()),
        "frames_without_contact": int(zc.all(axis=1).sum()),
        "volume_shape": list(vol.data.shape),
        "voxel_spacing_mm": spacing_m * 1e3,
        "volume_filled_fraction": float(vol.filled.mean()),
        "pixels_inserted": int(vol.n_pixels),
        "cloud_stride": int(cloud_stride),
        "us_cloud_points": int(len(pts)),
        "surface_cloud_points": int(len(sp)),
        "surface_cloud_source": source,
        "phantom": rec.phantom,
        "timings_s": timings,
        "volume_mask": rf.volume_mask.name,
        "volume_labels": rf.volume_labels.name,
        **push,
        "push_note": "volume.nrrd and volume_labels.nrrd show the tissue where the probe pushed it: "
        "tissue_push_mm_median below the phantom's rest anatomy (robust_core.scene.phantom)",
        "jugular_compressed": bool(compress_jugular and would_collapse),
        "jugular_would_collapse_in_a_living_neck": would_collapse,
        "jugular_area_fraction_min": float(alpha.min()),
        "jugular_area_fraction_median": float(np.median(alpha)),
        "iou_jugular_without_compression": (
            main["iou_jugular"] if not compress_jugular else main.get("iou_jugular_without_compression")
        ),
        "iou_jugular_with_compression": (
            main["iou_jugular"] if compress_jugular else main.get("iou_jugular_with_compression")
        ),
        "segmentation_method": "EPF (RECURS_FILTER, sigma_s 60, sigma_r 0.15) + 3-means on XYZ (m) RGB (/255)",
        "example_frames": examples,
        "ply_written": bool(ply),
    }
    return summary
