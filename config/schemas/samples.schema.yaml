$schema: "https://json-schema.org/draft/2020-12/schema"
description: One row of the sample sheet (config/samples.tsv); see config/README.md.
type: object
additionalProperties: false
properties:
  facade:
    type: string
    pattern: "^[A-Za-z0-9_-]+$"
    description: Unique facade id; names the results/{facade}/ folder.
  image:
    type: string
    minLength: 1
    description: Photo of the facade (original, not rectified).
  corners:
    type: string
    pattern: "^$|^\\s*-?[0-9.]+\\s*,\\s*-?[0-9.]+\\s*(;\\s*-?[0-9.]+\\s*,\\s*-?[0-9.]+\\s*){3}$"
    description: "Four facade corners in the photo, x1,y1;x2,y2;x3,y3;x4,y4 clockwise from top-left; empty for automatic rectification."
    default: ""
  width_m:
    type: number
    exclusiveMinimum: 0
    description: Real width of the facade rectangle in metres (optional, with height_m).
  height_m:
    type: number
    exclusiveMinimum: 0
    description: Real height of the facade rectangle in metres (optional, with width_m).
  survey:
    type: string
    minLength: 1
    description: Survey CSV (id,E,N,H,code) in the campaign CRS.
  gcp:
    type: string
    minLength: 1
    description: Control points in OpenDroneMap's gcp_list.txt convention.
  focal_px:
    type: number
    exclusiveMinimum: 0
    description: Focal length in pixels (optional; else EXIF, else the configured default).
  cx_px:
    type: number
    description: Principal point x in pixels (optional; default (W-1)/2).
  cy_px:
    type: number
    description: Principal point y in pixels (optional; default (H-1)/2).
  stereo_image:
    type: string
    description: Second photo from a camera shifted sideways (optional; the stereo baseline).
    default: ""
  stereo_baseline_m:
    type: number
    exclusiveMinimum: 0
    description: Sideways shift of the stereo camera in metres (with stereo_image).
  reference_mesh:
    type: string
    description: A reference surface of the facade (PLY, absolute campaign coordinates, faces wound outwards), e.g. a laser scan or the synthetic true mesh; the evaluation measures the model against it (optional).
    default: ""
required: [facade, image, corners, survey, gcp]
