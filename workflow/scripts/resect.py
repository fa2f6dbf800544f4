"""The camera pose from the control points and the wall planes from the survey (rule resect)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from pathlib import Path

from facade3d.camera import intrinsics_for
from facade3d.crs import LocalOrigin, crs_label, parse_crs
from facade3d.exchange import read_exif_focal_px, write_json
from facade3d.gcp import read_gcp_list
from facade3d.logs import log_to
from facade3d.resection import ResectionSettings, resect_facade, resection_record
from facade3d.samples import image_size, parse_corners, row_images
from facade3d.survey import read_survey

log_to(snakemake.log[0])

row = snakemake.params.row
photos = row_images(row)
sizes = {Path(p).name: image_size(p) for p in photos}
intrinsics = {}
for photo in photos:
    K, source = intrinsics_for(
        *sizes[Path(photo).name],
        row["focal_px"],
        row["cx_px"],
        row["cy_px"],
        read_exif_focal_px(photo),
        snakemake.params.default_focal_factor,
    )
    intrinsics[Path(photo).name] = (K, source, not source.startswith("default"))
survey = read_survey(snakemake.input.survey)
origin = LocalOrigin.around(survey[["E", "N", "H"]].to_numpy())
campaign_crs = parse_crs(snakemake.params.crs)
settings = ResectionSettings(**snakemake.params.options, seed=snakemake.params.seed)
facade = resect_facade(
    read_gcp_list(snakemake.input.gcp),
    snakemake.input.gcp,
    photos,
    sizes,
    intrinsics,
    campaign_crs,
    origin,
    survey,
    parse_corners(row["corners"]),
    settings,
)
write_json(snakemake.output.record, {**resection_record(facade, crs_label(campaign_crs), origin), "settings": settings.__dict__})
