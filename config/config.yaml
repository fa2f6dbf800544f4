# facade3d configuration. The defaults run the bundled synthetic demo campaign.
# Every key is described (type, default, limits) in config/schemas/config.schema.yaml;
# a misspelt or unknown key stops the run.

# Sample sheet: one row per facade view (columns: config/README.md).
samples: config/samples.tsv

# Campaign CRS of the survey and control points: an EPSG code or a PROJ string.
# The paper and the demo use GGRS87 / Greek Grid.
crs: "EPSG:2100"

# before_run: every input file is checked before any job (one bad file stops the run);
# per_facade: each facade's files are checked by its `inputs` job, so a bad file stops
# only that facade and `--keep-going` finishes the others (large or cluster campaigns).
input_checks: before_run

# Run the jobs of a local run in one worker process that has imported numpy, torch, open3d,
# ... once and forks a child per job (facade3d.worker; docs/performance.md): a façade's jobs
# take about half the time. Each job keeps its own process, log and exit status; `benchmark:`
# files then time the job's wall clock but not its CPU or memory. Cluster runs and
# `--no-hooks` run each job in its own interpreter as Snakemake does.
worker: true

# Real labelled facades (CMP, LabelMeFacade, RueMonge) used to train and evaluate
# the networks; relative to the working directory unless absolute.
data_root: ../shared/data

# Seed of every random choice (synthetic scenes, noise, splits, training).
seed: 2100

# The synthetic demo campaign with exact ground truth, built under results/campaign/.
# Turn off for a real campaign.
synthetic_campaign:
  enabled: true
  # What to build (scenes, walls, openings, cameras); the version is in the file name.
  recipe: resources/demo_campaign.v1.yaml
  # Photo size in pixels. Changing it moves the corners: then copy the generated
  # results/campaign/samples.tsv into config/samples.tsv (the run says so).
  width: 2048
  height: 1536
  # Rays per pixel along each axis for the photos (1 = none, 2 = 4x antialiasing).
  supersample: 1

# Rectification of each facade view (rectified.png, rectify.json).
rectify:
  # Largest side of the rectified image in pixels; smaller photos keep their resolution.
  max_size: 2048
  # Automatic rectification (rows with empty corners) stops below this confidence
  # and asks for corners instead of producing a skewed facade.
  auto_min_confidence: 0.5

# The facade grid on which depth and labels meet, one point per cell (width, height);
# the paper's is the segmentation's 256x256.
grid: [256, 256]

camera:
  # Focal length (pixels) when neither the sample sheet nor EXIF gives one, as a
  # multiple of the photo's longer side (1.2 ~ 50 mm on full frame; phones ~0.8-1.0).
  default_focal_factor: 1.2

# Single-image depth (FCRN-Depth), its training, and the other depth sources.
depth:
  # network (FCRN on the rectified photo), stereo (SGBM on stereo_image),
  # or ground_truth (the synthetic campaign's exact depth: the oracle).
  source: network
  # FCRN weights: the shipped relief model (docs/models.md), a checkpoint you bring (facade3d
  # format), both checked before any facade runs, or one the workflow trains when this path
  # is results/models/... (depth.train; e.g. results/models/fcrn_resnet18.pt). A relief model
  # needs the façade's size (width_m, height_m) or 2 control points on it.
  weights: resources/models/depth-relief-v1.pt
  # Fit the network depth's scale (and optionally a shift) to the control points' surveyed
  # distances (stereo depth is metric by its baseline; the oracle is exact).
  scale_fit:
    enabled: true
    with_shift: false
  train:
    # ResNet depth of the encoder: 18 trains on 2 CPU cores in minutes; 50 is the paper's.
    resnet_depth: 18
    # relief: metres from the wall plane on façades resampled to 0.04 m per pixel (the
    # shipped model; trained on results/training/relief); relative: depth / its median (a
    # rectified facade shows no absolute size; the control points give the scale); metric:
    # metres, as the paper on Make3D.
    target: relative
    # Torch threads (1 keeps a long training steady while the machine does other work).
    threads: 2
    epochs: 12
    batch_size: 8
    learning_rate: 0.0005
    # Learning rate falls linearly to 0 over this share of the epochs at the end.
    decay_share: 0
    # Height, width of the random training crops of relief views (inference tiles: 228 x 304).
    relief_crop: [228, 304]
    # (relief) Also give the network how obliquely the camera sees each façade pixel (from the
    # rectification's wall plane): a recess d deep shows a reveal d times that wide.
    view_slopes: false
    # Start from this checkpoint's weights (same ResNet depth and target; "" = random weights).
    init_from: ""
    # Validate and keep a moving average of the weights, moved by 1 - ema_decay towards the
    # network after every step (0.998: about the last 500 steps); 0 = the network's own weights.
    ema_decay: 0
    # fp32, or bf16: forward passes in bfloat16 where the CPU (AVX512-BF16, AMX) or GPU computes
    # it in hardware (refused where it would be emulated); docs/performance.md measures it.
    precision: fp32
    # Train on the synthetic facades warped to their wall rectangles (as the views are).
    rectified: true
    # Extra real RGB-D folders (empty = none): Make3D layout and NYU-style layout.
    make3d: ""
    nyu: ""
    # Train through torch.compile (needs g++; compiles for a minute or two, then ~1.2x faster
    # steps on 2 CPU cores: docs/performance.md).
    compile: false
    # auto = the GPU when torch sees one.
    device: auto

# Facade labels on the grid.
segmentation:
  # network (Pix2Pix or its cross-entropy twin on the rectified photo), or ground_truth
  # (the exact labels beside the photo, <stem>_labels.png: the oracle).
  source: network
  # Weights: the shipped model trained on real labelled facades (docs/models.md); a path
  # under results/models/ is trained by the workflow (segmentation.train, e.g. the demo's
  # synthetic-only results/models/segmentation_unet_ce_ngf8.pt); any other path is a
  # checkpoint you bring (facade3d format, or the reference pix2pix latest_net_G.pth
  # with reference_weights: true), checked before any facade runs.
  weights: resources/models/segmentation-v2.pt
  reference_weights: false
  train:
    # pix2pix (the paper's: U-Net-256 + PatchGAN, GAN + 100 x L1; config/paper.yaml) or
    # unet_ce (the same U-Net with cross-entropy, no GAN). The demo uses unet_ce, a plain
    # per-pixel loss for minutes of CPU (docs/decisions.md, docs/models.md).
    model: unet_ce
    # Generator / discriminator widths: 64 is the reference's (5 s per batch on 2 CPU
    # cores, a GPU job); 8 trains the demo in about 3 minutes.
    ngf: 8
    ndf: 8
    gan_mode: vanilla
    lambda_l1: 100
    epochs: 30
    batch_size: 4
    learning_rate: 0.0002
    beta1: 0.5
    # Learning rate falls linearly to 0 over this share of the epochs at the end.
    decay_share: 0
    # none, or median_frequency (class-balanced cross-entropy, unet_ce).
    class_weighting: none
    # null: the facade stretched to 256x256 (the paper's); N: native aspect at a shorter
    # side of N px (256x256 crops in training, overlapping tiles in inference).
    short_side: null
    # Native aspect: the crops' scale range (low, high), drawn log-uniformly.
    crop_scale: [0.75, 1.33]
    # Datasets (their train/validation parts; test parts are never used): synthetic
    # (results/training/synthetic), synthetic_variety (results/training/variety),
    # labelmefacade, cmp, ruemonge (under data_root).
    data: [synthetic]
    # Train through torch.compile (needs g++; compiles for a minute or two, then ~1.2x faster
    # steps on 2 CPU cores: docs/performance.md).
    compile: false
    # Validate and keep a moving average of the generator's weights, moved by 1 - ema_decay
    # towards it after every step (0.999: about the last 1 000 steps); 0 = its own weights.
    ema_decay: 0
    # fp32, or bf16 (unet_ce): forward passes in bfloat16 where the CPU (AVX512-BF16, AMX) or
    # GPU computes it in hardware (refused where it would be emulated).
    precision: fp32
    # auto = the GPU when torch sees one.
    device: auto

# Element instances and protrusions (elements.csv).
elements:
  # Classes whose blobs are elements.
  classes: [window, door]
  # Blobs smaller than this (grid pixels) are noise.
  min_area_px: 30
  # Blobs of a class smaller than this (square metres, where the facade's scale is known) are no
  # element of it: no door is 0.5 m^2 (a shadow or a dark corner labelled door is).
  min_area_m2: {door: 0.5}
  # Width (grid pixels) of the wall band around an element that its protrusion is measured against.
  band_px: 6
  # back_face: the depth of the opening's back face (the densest mode of its points' distances
  # behind the wall); median or mean (the paper's) of all its points, which the reveals seen at an
  # angle pull towards the wall (a 1.8 m door seen at 30 degrees comes out ~0.7 m short).
  protrusion: back_face
  # Openings deeper than this (metres) are hollow (the room behind is seen): no wall is this
  # thick, while recessed doors reach ~1.8 m. Hollow openings become holes in the mesh.
  hollow_depth_m: 2.0
  # Depth sources whose opening protrusions the reveal replaces where the survey outlines the
  # opening on the wall (facade3d.reveal): the resected camera predicts where the back face's far
  # edges appear at each depth, and the image edge they meet nearest the depth source's estimate
  # gives the recess.
  # On unseen facades it beats the single-image network; stereo and the exact depth are left
  # alone by default. Survey points on the back face take precedence over both. []: off.
  reveal_sources: [network]

# Feature identification and clearing on the labelled cloud (cloud_features.ply).
features:
  # Classes that are not the building, dropped by class index.
  drop_classes: [various, sky, road, pavement, vegetation, car]
  # Classes that are features; points further than depth_limit_m behind the wall join them.
  feature_classes: [window, door]
  depth_limit_m: 0.15
  # Statistical outlier removal (open3d): neighbours and standard-deviation ratio.
  outlier_neighbours: 20
  outlier_std_ratio: 2.0
  # Alpha shapes on the facade plane: triangles wider than this circumradius (m) split
  # regions; keep regions of at least this fraction of the largest, at most max_regions.
  alpha_radius_m: 0.25
  min_area_fraction: 0.02
  max_regions: 50

# Georeferencing on the survey (resection.json, cloud_registered.ply, registration.json).
registration:
  # resection: the camera resected from the control points, wall pixels cut with the survey's
  # wall planes, the relief of everything else from the depth source. similarity: the paper's
  # method (depth-lifted control points, then the point-to-surface refinement below).
  method: resection
  resection:
    # Control points farther than this from the pose of the others are blunders (pixels).
    blunder_px: 8.0
    # Focal lengths searched when neither the sheet nor EXIF gives one (x the longer side).
    focal_range: [0.3, 4.0]
    max_evaluations: 2000
    # Survey codes on the wall (corner: its surveyed corners; gcp: control points, most of them
    # on the wall; RANSAC leaves out those off it), and how far (m) a wall point may lie off its plane.
    wall_codes: [wall, corner, gcp]
    wall_inlier_m: 0.05
    # Corners and setbacks: further planes of at least min_plane_points within max_setback_m.
    max_planes: 3
    min_plane_points: 6
    max_setback_m: 5.0
    # Sheet corners farther than this (px) from the surveyed wall corners get a warning.
    corner_tolerance_px: 5.0
  # Wall points within this distance (m) of the depth's own wall plane fit it (the relief's zero).
  relief_inlier_m: 0.05
  # Points beyond the survey's extent of their wall by more than this (m) are dropped.
  extent_margin_m: 0.75
  # Surveyed opening outlines (outline_codes points on the wall plane), in the survey's order: a
  # step longer than this (m) starts the next opening. Code them opening:NAME to group by name.
  outline_link_m: 0.6
  # Without surveyed outlines the segmentation's elements are the openings; one covering more than
  # this share of the facade is wall it mistook (a brick wall labelled window) and stays on the wall.
  max_opening_share: 0.25
  # A facade whose check points' 3D RMS exceeds this (m) is not converged.
  check_tolerance_m: 0.05
  # A facade whose model extent on a wall disagrees with the survey's outline of that wall by
  # more than this (m) is not converged: it stops short of the outline, or reaches beyond it
  # by more than the survey's point spacing (a wrong frame, scale or corners).
  extent_tolerance_m: 0.25
  # The similarity method's settings:
  # Try every triple of control points and drop those disagreeing by more than inlier_m.
  robust: true
  inlier_m: 0.25
  # Refinement stops when the largest point-to-survey distance changes by less than this
  # fraction between two iterations (the paper's 0.5 %), or after max_iterations.
  tolerance: 0.005
  max_iterations: 20
  # Survey points within this distance of the facade plane make its surface (ledges stand
  # proud by centimetres; the next wall starts further off).
  survey_distance_m: 0.2
  # Survey codes of raised features (ledges): they get their own surface (triangles up to
  # raised_max_edge_m), so the wall between them and the wall points stays flat.
  raised_codes: [ledge]
  raised_max_edge_m: 1.0
  # A refinement whose survey surface covers less than this share of the wall points is
  # not converged: the cloud and the survey disagree (the paper's distorted oblique case).
  min_coverage: 0.5
  # warn: finish with converged false and a warning; fail: stop the run.
  on_no_convergence: warn
  # Put each feature's protrusion (elements.csv) into the cloud inside the survey's outline
  # of the opening (survey points with these codes); hollow openings are pushed
  # hollow_offset_m in and flagged so the mesh stage cuts them out.
  protrude: true
  outline_codes: [opening]
  # Outline points this close to a feature (on the wall plane) belong to it: a recess seen
  # at an angle shows its back face shifted by depth x tan(angle).
  outline_reach_m: 0.25
  hollow_offset_m: 0.3

# The textured facade model (mesh.obj/.glb/.ply).
mesh:
  # delaunay: the paper's (planar, sharp facades); poisson (open3d) for comparison: it rounds recesses.
  method: delaunay
  # Classes left out of the model.
  drop_classes: [various, sky, road, pavement, vegetation, car]
  # Longest kept edge in median grid-cell diagonals: longer ones bridge depth jumps and openings.
  max_edge_factor: 3.0
  # Triangles with an angle below this (degrees) are slivers.
  min_angle_deg: 2.0
  # Poisson only: octree depth, share of lowest-density vertices trimmed, neighbours for normals.
  poisson_depth: 9
  poisson_density_quantile: 0.05
  normal_neighbours: 16
  texture:
    # Longest side of diffuse.png and normal.png (pixels).
    max_size: 4096
    # Height per grey level (texels) of the normal map; larger = stronger relief.
    normal_strength: 8.0
    # Gaussian blur (pixels) before the gradients, against sensor noise.
    normal_blur_px: 1.0

# Deviation of each model from the survey (and the reference mesh where the sheet gives one).
deviation:
  # Survey points farther than this from the model's plane, or beyond its extent by more than
  # survey_margin_m, belong to other walls.
  survey_plane_distance_m: 1.0
  survey_margin_m: 0.5
  # Survey codes compared with ([] = all).
  survey_codes: []
  # Top of the colour scale (metres); null = the model's 95th percentile (recorded).
  scale_max_m: null
  # What colours deviation.ply: to_survey (the paper's) or to_truth (needs reference_mesh).
  colour_by: to_survey
  # Also evaluate the survey-only surface (the paper's "previous workflow").
  baseline: true
  histogram_bins: 40

# Heritage documentation: elevation orthophoto, DXF drawing, CityJSON.
heritage:
  # Orthophoto ground sampling distance (metres per pixel) and preview size.
  gsd_m: 0.005
  preview_max_px: 1600
  # DXF print scale 1:N (text sizes, title block).
  dxf_scale: 50
  # Survey points farther than this from the facade plane are not drawn (other walls).
  survey_tolerance_m: 0.25
  # Largest gap between the survey points of one ledge.
  ledge_gap_m: 1.0
  # An opening whose sill lies within this of the ground (the lowest surveyed point on the
  # wall, else the facade's foot) is a door in the drawing and CityJSON, whatever its label.
  door_sill_m: 0.3
  # CityJSON vertex quantisation (metres) and whether openings sit back by their protrusion.
  cityjson_scale_m: 0.001
  cityjson_recess: true

# Ground truth for Table 1 (facade,element,protrusion_m,...); "" when there is none. The default
# is the synthetic campaign's (absent when the campaign is off); any other path must exist.
ground_truth: results/campaign/ground_truth.csv

table1:
  # Depth sources measured side by side in Table 1 besides depth.source
  # (stereo needs stereo_image; ground_truth needs the exact depth beside the photos).
  compare_sources: [stereo, ground_truth]

# Randomized training facades (exact depth and labels) for the networks,
# built under results/training/synthetic/.
training_set:
  enabled: true
  # Number of facades; more trains better networks and costs ~0.1 s each.
  count: 200
  # Render size; the depth network reads 304x228 and the segmentation 256x256.
  width: 320
  height: 240

# Rectified metric views with exact relief for relief networks (depth.train.target: relief),
# built under results/training/relief/: façades of both synthetic recipes, and the real
# labelled photos made 3D (openings recessed, sills and cornices proud, balconies out) and
# textured with the photo, each seen from an oblique camera under a drawn sun.
relief_training_set:
  # Seeds other than the demo's training set's.
  seed: 2102
  synthetic: 500
  variety: 700
  real: [cmp, labelmefacade]
  # Views per real photo in each split part (test views are for evaluation only).
  views: {train: 3, val: 1, test: 1}
  # Recess ranges (metres) replacing the defaults of the photos made 3D (window 0.1-0.6, door
  # 0.1-0.6, shop 0.1-0.5), e.g. {door: [0.1, 1.2]}, and the share of those façades whose openings
  # each draw their own depth (0: one per class and façade, as for the shipped v1).
  recess_m: {}
  per_opening_share: 0.0

# Synthetic facades in the generator recipe's styles (brick, render, stone, timber, painted),
# for training on more than the demo's look; built only when segmentation.train.data names
# synthetic_variety (seeds far from the generalization benchmark's).
variety_training_set:
  recipe: resources/generalization_campaign.v2.yaml
  count: 300
  width: 640
  height: 480
