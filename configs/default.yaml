# semnav defaults; every key can be overridden by a --config file with the same layout.
orb:
  num_features: 1000
  num_levels: 8
  scale_factor: 1.2
  fast_threshold: 20
  fast_min_threshold: 3  # ORB-SLAM: 7; see benchmarks/results/fast_threshold.md
depth:
  min_depth: 0.2
  max_depth: 6.0
  edge_tolerance: 0.05
  border_fraction: 0.1
tracking:
  min_init_features: 500
  min_inliers: 30
  min_inliers_after_relocal: 50
  close_depth_factor: 40.0
  max_frames_between_keyframes: 30
  keyframe_tracked_ratio: 0.75
  local_keyframes: 80
  projection_radius: 7.0
  local_radius: 3.0
  relocalization_keyframes: 8
  descriptor_ratio: 0.9
  descriptor_max_distance: 80
  relocalization_candidates: 10
  new_map_after_s: 0.5
  new_map_after_frames: 5
  depth_tracking_max_s: 10.0
  depth_min_overlap: 0.6
  depth_max_rmse: 0.015
  depth_min_constraint: 0.01
  seed: 42
mapping:
  local_ba: true
  final_global_ba: true
  refine_frames: true
  refine_max_matches: 2000000
  refine_min_inliers: 80
  ba_extra_keyframes: 10
  triangulation_neighbours: 10
  min_found_ratio: 0.25
  min_observations: 3
  redundant_ratio: 0.9
  close_depth: 3.2
  wait_for_mapper_gap_s: 0.05  # frames further apart wait for local mapping first...
  wait_for_mapper_max_s: 0.5   # ...at most this long
places:
  vocabulary: shipped
  merge: true
  loop_closing: true
  merge_candidates: 5
  merge_min_inliers: 80
semantics:
  segment: true
  navigation: true
  navigation_rebuild_s: 1.0
  scene: indoor
  min_votes: 3.0
  min_ratio: 0.5
  min_confidence: 0.5
  confidence_weighted: false
  exclude_dynamic: true
  queue: 4
  threads: 1
guidance:
  enabled: true
  speak: espeak
  language: en
  verbosity: normal
  units: metres
  clock: false
  earcon: true
  corridor_width: 0.6
  corridor_ahead: 2.5
  still_hold_s: 1.0
  walking_gap_s: 3.0
  object_repeat_s: 30.0
local_mapping: true
localization_only: false
deterministic: false
