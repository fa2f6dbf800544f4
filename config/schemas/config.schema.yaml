$schema: "https://json-schema.org/draft/2020-12/schema"
description: facade3d workflow configuration (config/config.yaml)
type: object
additionalProperties: false
properties:
  samples:
    type: string
    description: Path of the tab-separated sample sheet, one row per facade view.
    default: config/samples.tsv
  crs:
    type: string
    description: Campaign CRS of the survey and control points (EPSG code or PROJ string), checked with pyproj.
    default: "EPSG:2100"
  input_checks:
    enum: [before_run, per_facade]
    description: Check every input file before any job (before_run), or each facade's in its inputs job so a bad file stops only its facade (per_facade).
    default: before_run
  worker:
    type: boolean
    description: Run a local run's jobs as children of one worker process that imported their packages once (facade3d.worker); off, every job starts its own interpreter.
    default: true
  data_root:
    type: string
    description: Folder holding the real labelled facade datasets (cmp_facade_base, labelmefacade, ruemonge2014_toy).
    default: ../shared/data
  seed:
    type: integer
    minimum: 0
    description: Seed of every random choice in the workflow.
    default: 2100
  synthetic_campaign:
    type: object
    additionalProperties: false
    description: The synthetic demo campaign with exact ground truth (results/campaign/).
    default: {}
    properties:
      enabled:
        type: boolean
        description: Build the synthetic campaign before the facades that use it.
        default: true
      recipe:
        type: string
        description: YAML recipe of the scenes, walls, openings and cameras.
        default: resources/demo_campaign.v1.yaml
      width:
        type: integer
        minimum: 64
        maximum: 8192
        description: Photo width in pixels.
        default: 2048
      height:
        type: integer
        minimum: 48
        maximum: 8192
        description: Photo height in pixels.
        default: 1536
      supersample:
        type: integer
        minimum: 1
        maximum: 4
        description: Rays per pixel along each axis for antialiased photos.
        default: 1
  rectify:
    type: object
    additionalProperties: false
    description: Rectification of each facade view.
    default: {}
    properties:
      max_size:
        type: integer
        minimum: 64
        maximum: 16384
        description: Largest side of the rectified image in pixels.
        default: 2048
      auto_min_confidence:
        type: number
        minimum: 0
        maximum: 1
        description: Automatic rectification below this confidence fails and asks for corners.
        default: 0.5
  grid:
    type: array
    items: {type: integer, minimum: 16, maximum: 4096}
    minItems: 2
    maxItems: 2
    description: Width and height of the facade grid on which depth and labels meet.
    default: [256, 256]
  camera:
    type: object
    additionalProperties: false
    default: {}
    description: Camera defaults for photos without focal length in the sheet or EXIF.
    properties:
      default_focal_factor:
        type: number
        exclusiveMinimum: 0
        maximum: 10
        description: Focal length in pixels as a multiple of the photo's longer side.
        default: 1.2
  depth:
    type: object
    additionalProperties: false
    default: {}
    description: Depth of each facade on its grid.
    properties:
      source:
        enum: [network, stereo, ground_truth]
        description: FCRN on the rectified photo, SGBM on the stereo pair, or the synthetic campaign's exact depth.
        default: network
      weights:
        type: string
        description: FCRN checkpoint (depth or relief); trained by the workflow (rule train_depth) when under results/models/, else brought (the shipped relief model by default).
        default: resources/models/depth-relief-v1.pt
      scale_fit:
        type: object
        additionalProperties: false
        default: {}
        properties:
          enabled:
            type: boolean
            description: Fit the depth's scale to the control points' surveyed distances.
            default: true
          with_shift:
            type: boolean
            description: Also fit an additive shift (needs control points at different depths).
            default: false
      train:
        type: object
        additionalProperties: false
        default: {}
        properties:
          resnet_depth:
            enum: [18, 34, 50]
            description: ResNet depth of the FCRN encoder.
            default: 18
          target:
            enum: [relief, relative, metric]
            description: Train on relief (metres from the wall plane, on the relief training set), on depth relative to its median, or in metres (both on the synthetic training set).
            default: relative
          threads:
            type: integer
            minimum: 1
            maximum: 256
            description: Torch threads of the training (1 keeps it steady on a machine doing other work).
            default: 2
          epochs:
            type: integer
            minimum: 1
            maximum: 10000
            description: Passes over the training set.
            default: 12
          batch_size:
            type: integer
            minimum: 1
            maximum: 512
            description: Images per optimiser step.
            default: 8
          learning_rate:
            type: number
            exclusiveMinimum: 0
            maximum: 1
            description: Adam learning rate.
            default: 0.0005
          decay_share:
            type: number
            minimum: 0
            maximum: 1
            description: The learning rate falls linearly to 0 over this share of the epochs at the end.
            default: 0
          relief_crop:
            type: array
            items:
              type: integer
              minimum: 32
              maximum: 4096
            minItems: 2
            maxItems: 2
            description: Height and width of the random crops of relief views (target relief); inference tiles stay 228 x 304.
            default: [228, 304]
          compile:
            type: boolean
            description: Train through torch.compile (fused kernels, same network; compiling takes a minute or two at the start; benchmarks/throughput.py measures it).
            default: false
          view_slopes:
            type: boolean
            description: (target relief) The network also sees how obliquely the camera looks at each façade pixel (two input channels from the rectification's wall plane), so that a reveal's width tells a recess depth.
            default: false
          ema_decay:
            type: number
            minimum: 0
            exclusiveMaximum: 1
            description: Validate and keep an exponential moving average of the weights and BatchNorm statistics, moved by 1 - ema_decay towards the network after every step (0.998 averages about 500 steps); 0 = the network's own weights.
            default: 0
          precision:
            enum: [fp32, bf16]
            description: The training's forward passes in fp32, or in bfloat16 (autocast; the loss, weights and Adam stay fp32) on a device that computes bf16 in hardware (a CPU with AVX512-BF16 or AMX, a GPU); refused where it would be emulated.
            default: fp32
          init_from:
            type: string
            description: A depth checkpoint of the same ResNet depth and target whose weights the training starts from (an image-only relief model's first convolution grows zero weights for the view slopes); empty = random weights.
            default: ""
          rectified:
            type: boolean
            description: Warp the synthetic facades to their wall rectangles before training.
            default: true
          make3d:
            type: string
            description: Folder of a Make3D-layout RGB-D set to add to training ("" = none).
            default: ""
          nyu:
            type: string
            description: Folder of an NYU-style RGB + 16-bit millimetre PNG set ("" = none).
            default: ""
          device:
            type: string
            pattern: "^(auto|cpu|cuda(:[0-9]+)?)$"
            description: Torch device for training; auto = the GPU when torch sees one.
            default: auto
  segmentation:
    type: object
    additionalProperties: false
    default: {}
    description: Facade labels on the grid.
    properties:
      source:
        enum: [network, ground_truth]
        description: network (the trained segmentation network on the rectified photo) or ground_truth (the exact labels beside the photo, the oracle).
        default: network
      weights:
        type: string
        description: Segmentation checkpoint; the shipped model by default, trained by the workflow when under results/models/, else brought.
        default: resources/models/segmentation-v2.pt
      reference_weights:
        type: boolean
        description: The weights are a reference pix2pix latest_net_G.pth (netG unet_256, batch norm).
        default: false
      train:
        type: object
        additionalProperties: false
        default: {}
        description: Training of the segmentation network (rule train_segmentation).
        properties:
          model:
            enum: [pix2pix, unet_ce]
            description: Pix2Pix (GAN + L1, the paper's) or the same U-Net with cross-entropy.
            default: unet_ce
          ngf:
            type: integer
            minimum: 1
            description: Generator width (64 in the reference implementation).
            default: 8
          ndf:
            type: integer
            minimum: 1
            description: Discriminator width.
            default: 8
          gan_mode:
            enum: [vanilla, lsgan]
            description: GAN loss (BCE or least squares).
            default: vanilla
          lambda_l1:
            type: number
            minimum: 0
            description: Weight of the L1 term.
            default: 100
          epochs:
            type: integer
            minimum: 1
            description: Training epochs (the validation part picks the best).
            default: 30
          batch_size:
            type: integer
            minimum: 1
            description: Images per batch (the paper's 4).
            default: 4
          learning_rate:
            type: number
            exclusiveMinimum: 0
            description: Adam learning rate.
            default: 0.0002
          beta1:
            type: number
            minimum: 0
            exclusiveMaximum: 1
            description: Adam beta1.
            default: 0.5
          decay_share:
            type: number
            minimum: 0
            maximum: 1
            description: Share of the epochs at the end over which the learning rate falls linearly to 0 (the reference pix2pix's 0.5).
            default: 0
          class_weighting:
            enum: [none, median_frequency]
            description: Cross-entropy class weights (unet_ce); median_frequency balances rare classes.
            default: none
          short_side:
            type: [integer, "null"]
            minimum: 256
            description: null = the facade stretched to 256x256 (the paper's); N = native aspect, scaled to a shorter side of N px, 256x256 crops in training and overlapping tiles in inference.
            default: null
          crop_scale:
            type: array
            items: {type: number, exclusiveMinimum: 0}
            minItems: 2
            maxItems: 2
            description: Native aspect (short_side) only, the random crops' scale range [low, high], drawn log-uniformly (1 = the façade at short_side).
            default: [0.75, 1.33]
          data:
            type: array
            minItems: 1
            items: {enum: [synthetic, synthetic_variety, labelmefacade, cmp, ruemonge]}
            description: Datasets to train on (synthetic = results/training/synthetic, synthetic_variety = results/training/variety; the others under data_root).
            default: [synthetic]
          repeat:
            type: object
            additionalProperties: {type: integer, minimum: 1}
            description: "Times each epoch sees a dataset's training images, by dataset name (1 when not named), e.g. {labelmefacade: 3}."
            default: {}
          partial_labels:
            type: object
            additionalProperties:
              type: object
              additionalProperties: {type: array, minItems: 1, items: {type: string}}
            description: "Labels known to leave things out, by dataset name: in that dataset's training part, a class read as any of the classes listed, e.g. {labelmefacade: {building: [building, window, door]}} (the loss then scores the probability of the set); validation and test keep the labels as drawn."
            default: {}
          compile:
            type: boolean
            description: Train the generator through torch.compile (fused kernels, same network; compiling takes a minute or two at the start; benchmarks/throughput.py measures it).
            default: false
          ema_decay:
            type: number
            minimum: 0
            exclusiveMaximum: 1
            description: Validate and keep an exponential moving average of the generator's weights and BatchNorm statistics, moved by 1 - ema_decay towards it after every step; 0 = the generator's own weights.
            default: 0
          precision:
            enum: [fp32, bf16]
            description: (unet_ce) The training's forward passes in fp32, or in bfloat16 (autocast; the loss, weights and Adam stay fp32) on a device that computes bf16 in hardware (a CPU with AVX512-BF16 or AMX, a GPU); refused where it would be emulated.
            default: fp32
          device:
            type: string
            description: auto (GPU when torch sees one), cpu, cuda, cuda:N.
            default: auto
  elements:
    type: object
    additionalProperties: false
    default: {}
    description: Element instances and protrusions.
    properties:
      classes:
        type: array
        items: {enum: [window, door]}
        minItems: 1
        description: Classes whose blobs are elements.
        default: [window, door]
      min_area_px:
        type: integer
        minimum: 1
        description: Smallest blob (grid pixels) that is an element.
        default: 30
      min_area_m2:
        type: object
        additionalProperties:
          type: number
          minimum: 0
        description: Smallest element of a class (square metres), where the facade's metric scale is known.
        default: {door: 0.5}
      band_px:
        type: integer
        minimum: 1
        maximum: 100
        description: Width of the wall band around an element, grid pixels.
        default: 6
      protrusion:
        enum: [back_face, median, mean]
        description: How an opening's depth behind the wall is measured from its points (back_face, the densest mode; the median; the paper's mean).
        default: back_face
      hollow_depth_m:
        type: number
        exclusiveMinimum: 0
        description: Openings deeper than this are hollow (the room behind is seen) and become holes in the mesh, metres.
        default: 2.0
      reveal_sources:
        type: array
        items: {enum: [network, stereo, ground_truth]}
        uniqueItems: true
        description: Depth sources whose opening protrusions the reveal seen in the photo replaces where the survey outlines the opening (facade3d.reveal); [] is off.
        default: [network]
  features:
    type: object
    additionalProperties: false
    default: {}
    description: Feature identification and clearing on the labelled cloud.
    properties:
      drop_classes:
        type: array
        items: {enum: [various, building, car, door, pavement, road, sky, vegetation, window]}
        description: Classes that are not the building, dropped by class index.
        default: [various, sky, road, pavement, vegetation, car]
      feature_classes:
        type: array
        items: {enum: [window, door]}
        description: Classes that are features.
        default: [window, door]
      depth_limit_m:
        type: number
        exclusiveMinimum: 0
        description: Points this far behind the wall plane are features whatever their label.
        default: 0.15
      outlier_neighbours:
        type: integer
        minimum: 1
        description: Neighbours of the statistical outlier removal.
        default: 20
      outlier_std_ratio:
        type: number
        exclusiveMinimum: 0
        description: Standard-deviation ratio of the statistical outlier removal.
        default: 2.0
      alpha_radius_m:
        type: number
        exclusiveMinimum: 0
        description: Largest circumradius of a triangle in an alpha-shape region, metres.
        default: 0.25
      min_area_fraction:
        type: number
        minimum: 0
        maximum: 1
        description: Regions smaller than this fraction of the largest are cleared.
        default: 0.02
      max_regions:
        type: integer
        minimum: 1
        description: At most this many feature regions are kept.
        default: 50
  registration:
    type: object
    additionalProperties: false
    default: {}
    description: Georeferencing on the survey.
    properties:
      method:
        enum: [resection, similarity]
        description: resection (the camera resected from the control points, the wall from the survey, the relief from the depth) or similarity (the paper's, on depth-lifted control points).
        default: resection
      resection:
        type: object
        additionalProperties: false
        default: {}
        description: Space resection and the survey's wall planes (method resection).
        properties:
          blunder_px:
            type: number
            exclusiveMinimum: 0
            description: Control points farther than this from the pose of the others are rejected as blunders, pixels.
            default: 8.0
          focal_range:
            type: array
            items: {type: number, exclusiveMinimum: 0}
            minItems: 2
            maxItems: 2
            description: Focal lengths searched when the focal is unknown, times the photo's longer side.
            default: [0.3, 4.0]
          max_evaluations:
            type: integer
            minimum: 10
            description: Levenberg-Marquardt function evaluations at most.
            default: 2000
          wall_codes:
            type: array
            items: {type: string}
            description: Survey codes of points on the wall (corner = the wall's surveyed corners; gcp = control points, off-plane ones are left out by RANSAC).
            default: [wall, corner, gcp]
          wall_inlier_m:
            type: number
            exclusiveMinimum: 0
            description: Largest distance of a survey point from its wall plane, metres.
            default: 0.05
          max_planes:
            type: integer
            minimum: 1
            description: Wall planes per facade at most (corners, setbacks).
            default: 3
          min_plane_points:
            type: integer
            minimum: 3
            description: Survey points a further wall plane needs.
            default: 6
          max_setback_m:
            type: number
            exclusiveMinimum: 0
            description: A further wall plane lies at most this far from the first, metres.
            default: 5.0
          corner_tolerance_px:
            type: number
            exclusiveMinimum: 0
            description: Sample-sheet corners farther than this from the surveyed wall corners projected into the photo get a warning, pixels.
            default: 5.0
      relief_inlier_m:
        type: number
        exclusiveMinimum: 0
        description: Wall points within this distance of the depth's wall plane fit it (method resection), metres.
        default: 0.05
      extent_margin_m:
        type: number
        minimum: 0
        description: Points beyond the survey's extent of their wall by more than this are dropped (method resection), metres.
        default: 0.75
      outline_link_m:
        type: number
        exclusiveMinimum: 0
        description: In the survey's order, a step longer than this between outline points of openings starts the next opening (codes opening:NAME group by name), metres.
        default: 0.6
      max_opening_share:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        description: Without surveyed outlines, a segmented element covering more than this share of the facade is taken for wall (method resection).
        default: 0.25
      check_tolerance_m:
        type: number
        exclusiveMinimum: 0
        description: A facade whose check points' 3D RMS exceeds this is not converged (both methods), metres.
        default: 0.05
      extent_tolerance_m:
        type: number
        exclusiveMinimum: 0
        description: A facade whose model extent on a wall stops inside the survey's outline of it, or reaches beyond it by more than the survey's point spacing, by more than this is not converged, metres.
        default: 0.25
      robust:
        type: boolean
        description: Reject control points that disagree with the best triple (exhaustive RANSAC).
        default: true
      inlier_m:
        type: number
        exclusiveMinimum: 0
        description: Largest control-point residual of an inlier, metres.
        default: 0.25
      tolerance:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        description: Relative change of the largest distance at which the refinement has converged.
        default: 0.005
      max_iterations:
        type: integer
        minimum: 1
        maximum: 1000
        description: Refinement iterations at most.
        default: 20
      survey_distance_m:
        type: number
        exclusiveMinimum: 0
        description: Survey points this close to the facade plane form its surface, metres.
        default: 0.2
      raised_codes:
        type: array
        items: {type: string}
        description: Survey codes of raised features (ledges), refined on a surface of their own.
        default: [ledge]
      raised_max_edge_m:
        type: number
        exclusiveMinimum: 0
        description: Longest triangle edge of a raised feature's surface, metres.
        default: 1.0
      min_coverage:
        type: number
        minimum: 0
        maximum: 1
        description: Least share of the wall points the survey surface must cover for the refinement to count as converged.
        default: 0.5
      on_no_convergence:
        enum: [warn, fail]
        description: Finish with converged false and a warning, or stop the run.
        default: warn
      protrude:
        type: boolean
        description: Give each feature its element's protrusion inside the survey outline of the opening.
        default: true
      outline_codes:
        type: array
        items: {type: string}
        description: Survey codes of the points that outline openings.
        default: [opening]
      outline_reach_m:
        type: number
        exclusiveMinimum: 0
        description: Outline survey points this close to a feature (on the wall plane) belong to it, metres.
        default: 0.25
      hollow_offset_m:
        type: number
        minimum: 0
        description: How far hollow openings are pushed in before the mesh cuts them out, metres.
        default: 0.3
  mesh:
    type: object
    additionalProperties: false
    default: {}
    description: Triangulation, textures and exports of the facade model.
    properties:
      method:
        enum: [delaunay, poisson]
        description: Grid Delaunay (the paper's) or open3d Poisson reconstruction.
        default: delaunay
      drop_classes:
        type: array
        items: {enum: [various, building, car, door, pavement, road, sky, vegetation, window]}
        description: eTRIMS classes left out of the model.
        default: [various, sky, road, pavement, vegetation, car]
      max_edge_factor:
        type: number
        minimum: 1
        description: Longest kept edge, in median grid-cell diagonals.
        default: 3.0
      min_angle_deg:
        type: number
        minimum: 0
        exclusiveMaximum: 60
        description: Triangles with a smaller angle are dropped, degrees.
        default: 2.0
      poisson_depth:
        type: integer
        minimum: 5
        maximum: 12
        description: Poisson octree depth.
        default: 9
      poisson_density_quantile:
        type: number
        minimum: 0
        exclusiveMaximum: 1
        description: Share of the lowest-density Poisson vertices trimmed.
        default: 0.05
      normal_neighbours:
        type: integer
        minimum: 3
        description: Neighbours for the normals Poisson needs.
        default: 16
      texture:
        type: object
        additionalProperties: false
        default: {}
        description: Diffuse and normal maps.
        properties:
          max_size:
            type: integer
            minimum: 16
            description: Longest side of the texture images, pixels.
            default: 4096
          normal_strength:
            type: number
            exclusiveMinimum: 0
            description: Height per grey level of the normal map, texels.
            default: 8.0
          normal_blur_px:
            type: number
            minimum: 0
            description: Gaussian blur before the gradients, pixels.
            default: 1.0
  deviation:
    type: object
    additionalProperties: false
    default: {}
    description: Deviation of each model from the survey and the reference mesh.
    properties:
      survey_plane_distance_m:
        type: number
        exclusiveMinimum: 0
        description: Survey points farther from the model's plane belong to other walls, metres.
        default: 1.0
      survey_margin_m:
        type: number
        minimum: 0
        description: How far beyond the model's extent survey points still count, metres.
        default: 0.5
      survey_codes:
        type: array
        items: {type: string}
        description: Survey codes compared with (empty = all).
        default: []
      scale_max_m:
        type: [number, "null"]
        exclusiveMinimum: 0
        description: Top of the colour scale, metres; null = the model's 95th percentile.
        default: null
      colour_by:
        enum: [to_survey, to_truth]
        description: The measure that colours deviation.ply.
        default: to_survey
      baseline:
        type: boolean
        description: Also evaluate the survey-only surface (the paper's previous workflow).
        default: true
      histogram_bins:
        type: integer
        minimum: 1
        description: Bins of each histogram.
        default: 40
  heritage:
    type: object
    additionalProperties: false
    default: {}
    description: Elevation orthophoto, DXF elevation drawing and CityJSON of each facade.
    properties:
      gsd_m:
        type: number
        exclusiveMinimum: 0
        description: Orthophoto ground sampling distance, metres per pixel.
        default: 0.005
      preview_max_px:
        type: integer
        minimum: 64
        description: Longest side of the orthophoto preview with its scale bar, pixels.
        default: 1600
      dxf_scale:
        type: number
        exclusiveMinimum: 0
        description: Print scale 1:N of the DXF drawing.
        default: 50
      survey_tolerance_m:
        type: number
        exclusiveMinimum: 0
        description: Survey points farther from the facade plane are not drawn, metres.
        default: 0.25
      ledge_gap_m:
        type: number
        exclusiveMinimum: 0
        description: Largest gap between survey points of one ledge, metres.
        default: 1.0
      door_sill_m:
        type: number
        minimum: 0
        description: An opening whose sill lies within this of the ground (the lowest surveyed point on the wall, else the facade's foot) is a door, metres.
        default: 0.3
      cityjson_scale_m:
        type: number
        exclusiveMinimum: 0
        description: CityJSON vertex quantisation, metres.
        default: 0.001
      cityjson_recess:
        type: boolean
        description: Set the openings' surfaces back by their protrusion.
        default: true
  ground_truth:
    type: string
    description: Ground-truth protrusions (facade,element,protrusion_m,...) for Table 1; "" for none. The synthetic campaign's results/campaign/ground_truth.csv is absent when the campaign is off; any other path must exist.
    default: ""
  table1:
    type: object
    additionalProperties: false
    default: {}
    description: The paper's Table 1.
    properties:
      compare_sources:
        type: array
        items: {enum: [network, stereo, ground_truth]}
        description: Depth sources measured side by side besides depth.source.
        default: []
  training_set:
    type: object
    additionalProperties: false
    description: Randomized synthetic training facades (results/training/synthetic/).
    default: {}
    properties:
      enabled:
        type: boolean
        description: Build the training set as part of the default target.
        default: true
      count:
        type: integer
        minimum: 1
        maximum: 100000
        description: Number of random facades.
        default: 200
      width:
        type: integer
        minimum: 32
        maximum: 4096
        description: Render width in pixels.
        default: 320
      height:
        type: integer
        minimum: 32
        maximum: 4096
        description: Render height in pixels.
        default: 240
  relief_training_set:
    type: object
    additionalProperties: false
    description: Rectified metric views with exact relief (results/training/relief/), built when depth.train.target is relief.
    default: {}
    properties:
      seed:
        type: integer
        minimum: 0
        description: Seed of the façades, cameras, suns and drawn reliefs.
        default: 2102
      synthetic:
        type: integer
        minimum: 0
        maximum: 100000
        description: Façades of the demo's random recipe.
        default: 500
      variety:
        type: integer
        minimum: 0
        maximum: 100000
        description: Façades drawn from variety_training_set.recipe's styles.
        default: 700
      real:
        type: array
        items:
          enum: [cmp, labelmefacade]
        description: Real labelled datasets (under data_root) made 3D and textured with their photos.
        default: [cmp, labelmefacade]
      views:
        type: object
        additionalProperties: false
        description: Views per real photo in each split part.
        default: {}
        properties:
          train: {type: integer, minimum: 0, default: 3}
          val: {type: integer, minimum: 0, default: 1}
          test: {type: integer, minimum: 0, default: 1}
      recess_m:
        type: object
        additionalProperties: false
        description: Recess ranges (metres, [low, high]) of the photos made 3D that replace the defaults (window 0.1-0.6, door 0.1-0.6, shop 0.1-0.5).
        default: {}
        properties:
          window: {type: array, items: {type: number, minimum: 0, maximum: 2.5}, minItems: 2, maxItems: 2}
          door: {type: array, items: {type: number, minimum: 0, maximum: 2.5}, minItems: 2, maxItems: 2}
          shop: {type: array, items: {type: number, minimum: 0, maximum: 2.5}, minItems: 2, maxItems: 2}
      per_opening_share:
        type: number
        minimum: 0
        maximum: 1
        description: Share of the photos made 3D whose windows, doors and shops each draw their own depth (0 = one per class and façade).
        default: 0.0
  variety_training_set:
    type: object
    additionalProperties: false
    description: Synthetic training facades drawn from a generator recipe's styles (results/training/variety/), built when segmentation.train.data names synthetic_variety.
    default: {}
    properties:
      recipe:
        type: string
        description: Generator recipe (its draw section gives the styles).
        default: resources/generalization_campaign.v2.yaml
      count:
        type: integer
        minimum: 1
        maximum: 100000
        description: Number of facades.
        default: 300
      width:
        type: integer
        minimum: 32
        maximum: 4096
        description: Render width in pixels.
        default: 640
      height:
        type: integer
        minimum: 32
        maximum: 4096
        description: Render height in pixels.
        default: 480
required: [samples, crs]
