# Recipe of the bundled demo campaign (version 1): two case studies in the spirit of
# the paper. Geometry is exact; `facade3d.synth.campaign` turns this recipe plus the
# seed and image size from config/config.yaml into photos, surveys and ground truth.
# Lengths in metres; facade coordinates (s along the wall, t up, d outward) are
# relative to the wall's bottom-left corner seen from outside.
version: 1
crs: "EPSG:2100"            # GGRS87 / Greek Grid, as in the paper
survey_sigma_m: 0.005        # total-station noise per axis
gcp_pixel_sigma_px: 0.3      # how precisely control points are clicked in the photos
stereo_baseline_m: 0.40      # sideways shift of the second (stereo) camera
scenes:
  historic:                  # Venetian-arsenal-like stone building (the paper's Neoria)
    corner: [502012.35, 3931044.80, 4.20]   # E, N, H of the front wall's bottom-left corner
    bearing_deg: 17.0        # direction of the front wall, degrees counter-clockwise from east
    size: [14.0, 10.0, 9.0]  # front width, side depth, height
    material: stone
    lighting: {sun_azimuth_deg: 235.0, sun_elevation_deg: 38.0}
    walls:
      front:
        index: 0
        openings:
          - {name: window_left_bottom, kind: window, s0: 2.0, t0: 1.3, width: 1.4, height: 2.0, depth: 0.52, description: "front view, left bottom window"}
          - {name: window_right_bottom, kind: window, s0: 10.6, t0: 1.3, width: 1.4, height: 2.0, depth: 0.58, description: "front view, right bottom window"}
          - {name: window_middle_up, kind: window, s0: 6.3, t0: 5.0, width: 1.4, height: 2.6, depth: 0.65, arch: true, description: "front view, middle up window"}
      side:
        index: 1
        openings:
          - {name: door, kind: door, s0: 3.75, t0: 0.0, width: 2.5, height: 4.2, depth: 1.75, arch: true, description: "side view, arched door"}
        ledges:
          - {name: ledge_left, s0: 2.85, t0: 0.0, width: 0.55, height: 3.4, depth: 0.07, description: "ledge left of the door (survey only)"}
          - {name: ledge_right, s0: 6.6, t0: 0.0, width: 0.55, height: 3.4, depth: 0.07, description: "ledge right of the door (survey only)"}
    props:
      - {kind: tree, wall: front, s: -1.8, d: 4.0, height: 6.0, crown: 1.9}
      - {kind: bush, wall: side, s: 11.5, d: 3.0, crown: 1.1}
      - {kind: car, wall: front, s: 19.5, d: 6.5, heading_deg: 0.0}
    views:
      front: {wall: front, eye: [6.2, 1.6, 15.5], target: [7.0, 4.3, 0.0], hfov_deg: 62.0, facades: [front]}
      side: {wall: side, eye: [5.6, 1.6, 13.0], target: [5.0, 3.9, 0.0], hfov_deg: 62.0, facades: [side]}
  modern:                    # smooth rendered building seen obliquely (two sides in one photo)
    corner: [502483.10, 3930871.60, 6.80]
    bearing_deg: -32.0
    size: [12.0, 9.0, 7.5]
    material: "plaster:0.80,0.79,0.75"
    wall_thickness: 0.30     # depth of the reveals of hollow openings
    lighting: {sun_azimuth_deg: 150.0, sun_elevation_deg: 45.0}
    walls:
      front:
        index: 0
        openings:
          - {name: window_large, kind: window, s0: 3.0, t0: 3.7, width: 5.0, height: 2.4, depth: 0.30, hollow: true, description: "main wide window (hollow)"}
          - {name: window_small, kind: window, s0: 4.8, t0: 1.5, width: 1.4, height: 1.2, depth: 0.30, hollow: true, description: "small window under the main one (hollow)"}
      side:
        index: 1
    props:
      - {kind: tree, wall: front, s: -2.5, d: 3.5, height: 6.0, crown: 1.8}
      - {kind: car, wall: side, s: 13.5, d: 4.5, heading_deg: 90.0}
    views:
      oblique: {wall: front, eye: [19.5, 1.6, 12.5], target: [11.0, 3.4, -2.0], hfov_deg: 66.0, facades: [front, side]}
