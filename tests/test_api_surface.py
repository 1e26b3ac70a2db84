"""The public API surface (kornia-style): a name that disappears from ``__all__`` is a break.

Adding a name is fine (add it here too); removing or renaming one must be a deliberate,
announced change. Every listed name must also resolve (the lazy re-exports point at real
objects).
"""

from __future__ import annotations

import importlib
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).parents[1]

SURFACE = {
    "sedift_data": {
        "BoardSpec", "BuildConfig", "BuildSummary", "CalibrationConfig", "CalibrationError",
        "CapturePrefetch", "atomic_path", "atomic_write_bytes", "atomic_write_text",
        "prefetch_capture_dirs",
        "CalibrationResult", "Camera", "CameraMeta", "Capture", "CaptureCandidate",
        "CaptureFormatError", "CaptureTimeError", "CheckpointError", "DEFAULT_TZ", "Dataset",
        "DatasetError", "Description", "FlirFormatError", "FlirImage", "InputNotFoundError",
        "MIN_DEPTH_M", "Manifest", "OUT_HW", "ParallaxTable", "PipInfo", "Position",
        "PrefetchStats", "RadiometricParams", "RegisteredPair", "Registrar", "Rig", "RigFileError",
        "SCHEMA_VERSION", "Sample", "SediftError", "ShardEntry", "ShardInfo", "ShardReader",
        "ShardSchemaError", "ShardWriter", "SynthConfig", "SynthOutputError", "SynthResult",
        "VerifyReport", "WeatherClient", "WeatherConfig", "WeatherFileError", "WeatherGapError",
        "WeatherHistory", "WeatherQuery", "WeatherRateLimitError", "WeatherUnavailableError",
        "__version__", "assign_split", "available_rigs", "build_dataset", "calibrate_rig",
        "check_zone", "contact_sheet", "describe_path", "find_captures", "open_dataset",
        "open_shards", "parallax_bound_px", "parallax_depth_m", "parallax_table", "raw_to_temp_c",
        "read_capture", "read_flir", "read_manifest", "read_rig", "read_shard_info",
        "register_capture", "resolve_capture_time", "rig_from_pip_files", "run_calibration",
        "sha256_file", "synth_session", "temp_c_to_raw", "verify_dataset", "write_fff",
        "write_flir_jpeg", "write_manifest", "write_rig",
        # the CLI's and sedift_model's needs, public since the face is the package (issue 13)
        "CaptureSummary", "ExportSummary", "Geometry", "ImportConfig", "ImportSummary",
        "REJECT_REASONS", "RIG_FORMATS", "WeatherStore", "default_store_path", "describe_capture",
        "export_dataset", "export_rig", "format_calibration_summary", "hour_to_datetime",
        "import_aligned", "import_rig", "read_homography", "tqdm_disable",
    },
    "sedift_model": {
        "CheckpointInfo", "EpochSampler", "EvaluationConfig", "EvaluationReport", "MatchingConfig",
        "NetworkConfig", "Normalisation", "PatchDiscriminator", "PredictConfig", "SediftDataset",
        "SediftUNet", "TrainConfig", "TrainResult", "auc", "build_discriminator", "build_network",
        "compare_reports", "compute_normalisation", "eer", "load_checkpoint", "load_vgg16_encoder",
        "masked_l1", "match_features", "match_images", "read_checkpoint", "read_report",
        "roc_curve", "save_checkpoint", "Surf", "SurfConfig", "surf_detect_and_compute",
    },
}


@pytest.mark.parametrize("pkg", sorted(SURFACE))
def test_no_public_name_disappears(pkg: str) -> None:
    module = importlib.import_module(pkg)
    missing = SURFACE[pkg] - set(module.__all__)
    assert not missing, f"{pkg} lost public names: {sorted(missing)}"


@pytest.mark.parametrize("pkg", sorted(SURFACE))
def test_every_public_name_resolves(pkg: str) -> None:
    module = importlib.import_module(pkg)
    for name in module.__all__:
        value = getattr(module, name)  # AttributeError when the stub points at nothing
        if callable(value) and hasattr(value, "__module__"):
            assert value.__module__.startswith(pkg), f"{pkg}.{name} comes from {value.__module__}"


def test_import_stays_cheap_and_names_carry_types() -> None:
    """The lazy loader imports nothing heavy up front; the stub gives mypy the real objects."""
    code = (
        "import sys, sedift_data, sedift_model\n"
        "heavy = {'cv2', 'h5py', 'pandas', 'torch'} & set(sys.modules)\n"
        "assert not heavy, heavy\n"
        "assert sedift_data.MIN_DEPTH_M == 2.5 and sedift_data.OUT_HW == (480, 640)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    stub = (ROOT / "sedift_data" / "__init__.pyi").read_text(encoding="utf-8")
    assert "from .capture import" in stub and "read_capture as read_capture" in stub
