# Generator recipe (version 2) of the generalization campaign: façades the project was not tuned on.
# Instead of fixed scenes it holds ranges; `facade3d.synth.variety.draw_recipe` draws every façade
# from the seed (config `seed:`, or `benchmarks/generalization.py --seeds`): material family and
# tint, storeys, opening grid, shapes and recesses, string courses and pilasters, sun, and the
# camera's yaw, pitch and focal length. Seeds used for training (config/config.yaml's seed 2100
# and the training set's) are never used to measure. Lengths in metres.
version: 2
crs: "EPSG:2100"
survey_sigma_m: 0.005        # total-station noise per axis
gcp_pixel_sigma_px: 0.3      # how precisely control points are clicked in the photos
stereo_baseline_m: 0.40
survey_corners: true         # the wall's four corners are surveyed ...
gcp_inset_m: 0.0             # ... and used as control points where they are visible
gcp_at_openings: true        # openings' bottom corners are control point candidates too
survey_back_points: true     # 3 x 3 points on the back face of each closed opening
draw:
  facades: 6
  materials: [brick, render, stone, timber, painted]
  storeys: [1, 5]
  storey_height_m: [2.8, 3.6]
  width_m: [7.0, 22.0]
  openings: [2, 20]
  recess_m: [0.1, 1.8]
  deep_share: 0.2            # share of openings drawn deeper than 0.9 m (loggias, deep doors)
  arch_share: 0.3
  ground_floor: [0.5, 0.3, 0.2]   # doors / shop windows / garage doors, probabilities
  string_course_share: 0.5
  pilaster_share: 0.3
  tree_share: 0.3
  yaw_deg: 35.0              # camera yaw up to +-35 degrees from the wall's normal
  pitch_deg: [-3.0, 12.0]
  focal_px_per_1600: [1100.0, 1800.0]
