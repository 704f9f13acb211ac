"""blurlib: optical blur and visual looming for monocular obstacle avoidance.

A reproduction, and extension, of "Monocular Vision, Optical Blur and Visual Looming as a
Basis for Mobile Robot Obstacle Avoidance". Data flows one way:
from the optics and the camera through the estimator, looming and filters to the
experiment's tables and their consumers (calibration, the report, figures); the map of
modules by stage and the walls between them are in docs/CONTRIBUTING.md.

The names most users need are re-exported here::

    import blurlib
    bm = blurlib.blur_map(image)            # per-block blur sigma (px), NaN + reason
    r = blurlib.mean_blur(image)            # the paper's window average (px)
    L = blurlib.looming(blur_series)        # L = dr / r per frame
    Lma = blurlib.moving_average(L, 15)     # the paper's smoothing
"""

# the stages, lowest first (docs/CONTRIBUTING.md): frames in, the world, the estimator,
# from blur to a warning, the experiment's tables
from . import io, simulate, estimate, collision, analysis
from .analysis.avoidance import CUES, AvoidanceResult, closed_loop, closed_loop_cues, stop_table
from .analysis.calibrate import (
    BlurRangeCalibration,
    QuadratureCalibration,
    calibrate_focus_offset,
    calibrate_quadrature,
    corrected_results,
    defocus,
    fit_blur_quadrature,
    fit_blur_vs_inverse_range,
    focus_from_both_sides,
    quadrature_results,
    select_side,
    spearman_by_side,
    thin_lens_blur,
)
from .collision.cues import cue_looming_table, edge_line_positions, projected_scale, sequence_cues, synthetic_cues
from .io.datasets import ImageSequence, VideoFrames, load_fpd_xp005, load_image_folder, load_synthetic, load_video, read_image
from .estimate import (
    DEFAULT_LEVELS,
    BlockModel,
    BlockStatus,
    BlurMap,
    DefectMap,
    EstimatorSettings,
    JPEGWarning,
    PSFFit,
    PSFModel,
    TextureTracker,
    WindowStats,
    WindowTexture,
    blur_map,
    central_window,
    find_defects,
    invert_ratio,
    jpeg_steps,
    MeasuredPSF,
    load_psf,
    mean_blur,
    measure_noise,
    measure_psf,
    psf_fit,
    save_psf,
    reblur_ratio,
    repair_defects,
    track_texture,
    window_texture,
)
from .collision.filters import kalman_filter, moving_average
from .collision.looming import collision_warning, looming, looming_threshold, time_to_contact, true_looming
from .simulate.optics import (
    LENS_4_3MM,
    LENS_8MM,
    LENS_25MM,
    LENS_50MM,
    LENS_PRESETS,
    PAPER_LENSES,
    Camera,
    Lens,
    blur_at_infinity_mm,
    blur_circle_mm,
    blur_circle_px,
    blur_sigma_px,
    depth_of_field,
    magnification,
    paper_camera,
)

# the online monitor, videos and many recordings (docs/realtime.md)
from .analysis.batch import blur_sequences
from .collision.monitor import BlurMeasurement, LoomingMonitor, MonitorState
from .analysis.calibrate import LensCalibration, calibrate_lens, load_calibration

from ._version import __version__
