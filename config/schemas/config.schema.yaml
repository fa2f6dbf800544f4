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
required: [samples, crs]
